"""Figures of a point-to-point run: time series with the phases shaded, and a stick diagram.

Plotting only (matplotlib Figure objects, no pyplot, no backend switch); the numbers come from
:class:`passivearm.motion.run.PTPRun`. (This module was ``passivearm.motion.plot``: figures
live in the report layer.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from passivearm.motion.run import stick_frames  # noqa: E402
from passivearm.report.canvas import subplots
from passivearm.report.output import save_figure  # noqa: E402

_PHASE_COLOURS = {"couple": "#d6eaf8", "spin": "#fdebd0", "launch": "#fadbd8",
                  "escape": "#f5cba7", "lock": "#e8e8e8", "settle": "#f2f2f2",
                  "hold": "#ffffff"}


def _style():
    import matplotlib

    from passivearm.report.figures import STYLE

    return matplotlib.rc_context(STYLE)


def plot_timeseries(run):
    """Tip error, joint angles, motor torque and brake states against time, phases shaded
    (the legend names them), in the report's style (passivearm.report.figures.STYLE)."""
    from matplotlib.patches import Patch

    from passivearm.report.figures import COLOURS

    res = run.result
    goal = run.plan.goal
    with _style():
        fig, axs = subplots(4, 1, figsize=(6.4, 7.2), sharex=True, layout="constrained")
        for ax in axs:
            for ph in run.executed:
                ax.axvspan(ph.t_start, ph.t_end, color=_PHASE_COLOURS.get(ph.kind, "#ffffff"),
                           lw=0, zorder=0)
        err = np.hypot(res.coord("x") - goal[0], res.coord("y") - goal[1])
        axs[0].semilogy(res.t, np.maximum(err, 1e-9), color=COLOURS[0], label="|tip - goal|")
        axs[0].axhline(1e-4, color=COLOURS[1], ls="--", lw=1.0, label="0.1 mm (success)")
        axs[0].set(ylabel="tip error [m]",
                   title=f"goto ({goal[0]:g}, {goal[1]:g}) m: tip error, joints, torque, brake")
        passive_joints = set((res.arm_spec or {}).get("passive", ()))
        for j, name in enumerate(res.joint_names):
            passive = j in passive_joints
            axs[1].plot(res.t, np.degrees(res.q[:, j]), color=COLOURS[j % len(COLOURS)],
                        ls="--" if passive else "-",
                        label=f"{name}" + (" (passive)" if passive else ""))
        axs[1].set_ylabel("joint angle [deg]")
        axs[1].legend(loc="best", fontsize=7)
        for k in range(res.tau.shape[1]):
            axs[2].plot(res.t, res.tau[:, k], color=COLOURS[k % len(COLOURS)],
                        label=f"motor {k + 1}")
        axs[2].set_ylabel(r"motor torque $\tau$ [N m]")
        braked = [j for j in range(len(res.joint_names)) if res.locked[:, j].any()]
        for i, j in enumerate(braked):
            axs[3].step(res.t, res.locked[:, j] + 0.03 * i, where="post",
                        color=COLOURS[(j + 1) % len(COLOURS)], label=res.joint_names[j])
        axs[3].set(ylabel="brake locked [1]", xlabel="time t [s]", ylim=(-0.1, 1.2))
        if braked:
            axs[3].legend(loc="best", fontsize=7)
        kinds = list(dict.fromkeys(p.kind for p in run.executed))
        patches = [Patch(color=_PHASE_COLOURS.get(k, "#ffffff"), ec="0.6", label=k)
                   for k in kinds]
        h, lab = axs[0].get_legend_handles_labels()
        axs[0].legend(h + patches, lab + [f"phase: {k}" for k in kinds], loc="upper right",
                      fontsize=7, ncol=2)
    return fig


def plot_stick(arm, run, *, count: int = 24):
    """Stick diagram of the motion in the report's style: postures (fainter = earlier; grey
    while every brake is locked, blue while one is released), the tip path, start and goal."""
    from matplotlib.lines import Line2D

    from passivearm.report.figures import COLOURS

    res = run.result
    times, frames = stick_frames(arm, res, count=count)
    with _style():
        fig, ax = subplots(figsize=(5.0, 5.0), layout="constrained")
        t_end = times[-1] if times[-1] > 0 else 1.0
        braked = list(arm.actuation.brakes)
        for tk, pts in zip(times, frames, strict=True):
            k = int(np.searchsorted(res.t, tk))
            k = min(k, len(res.t) - 1)
            all_locked = bool(res.locked[k, braked].all()) if braked else True
            colour = "0.6" if all_locked else COLOURS[0]
            alpha = 0.25 + 0.75 * tk / t_end
            ax.plot(pts[:, 0], pts[:, 1], "-", color=colour, alpha=alpha, lw=1.0)
            ax.plot(pts[1:, 0], pts[1:, 1], "o", color=colour, alpha=alpha, ms=2.5)
        ax.plot(res.coord("x"), res.coord("y"), "k-", lw=0.8)
        ax.plot(*res.p[0, :2], "o", color=COLOURS[2], ms=6)
        ax.plot(*run.plan.goal, "*", color="gold", mec="k", ms=12)
        ax.plot([0], [0], "ks", ms=5)
        handles = [Line2D([], [], color="0.6", marker="o", ms=2.5, label="posture, brake locked"),
                   Line2D([], [], color=COLOURS[0], marker="o", ms=2.5,
                          label="posture, brake released"),
                   Line2D([], [], color="k", lw=0.8, label="tip path"),
                   Line2D([], [], color=COLOURS[2], marker="o", ls="none", label="start"),
                   Line2D([], [], color="gold", mec="k", marker="*", ms=10, ls="none",
                          label="goal")]
        ax.set(xlabel="tip x [m]", ylabel="tip y [m]",
               title="stick diagram (fainter = earlier)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(handles=handles, loc="best", fontsize=7)
    return fig


def save(fig, path_stem) -> list:
    """Save as PNG and SVG (atomic writes) and close; returns the paths."""
    p = Path(path_stem)
    return save_figure(fig, p.parent, p.name)
