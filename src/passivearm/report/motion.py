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


def plot_timeseries(run):
    """Tip error, joint angles, motor torque and brake states against time, phases shaded."""
    res = run.result
    goal = run.plan.goal
    fig, axs = subplots(4, 1, figsize=(7.0, 8.0), sharex=True, layout="constrained")
    for ax in axs:
        for ph in run.executed:
            ax.axvspan(ph.t_start, ph.t_end, color=_PHASE_COLOURS.get(ph.kind, "#ffffff"),
                       lw=0)
    err = np.hypot(res.coord("x") - goal[0], res.coord("y") - goal[1])
    axs[0].semilogy(res.t, np.maximum(err, 1e-9), "k")
    axs[0].axhline(1e-4, color="r", ls="--", lw=0.9, label="0.1 mm")
    axs[0].set_ylabel("tip error [m]")
    axs[0].legend(loc="upper right", fontsize=7)
    for j, name in enumerate(res.joint_names):
        axs[1].plot(res.t, np.degrees(res.q[:, j]), label=name)
    axs[1].set_ylabel("joint angle [deg]")
    axs[1].legend(loc="best", fontsize=7)
    for k in range(res.tau.shape[1]):
        axs[2].plot(res.t, res.tau[:, k], label=f"motor {k + 1}")
    axs[2].set_ylabel(r"$\tau$ [N m]")
    for j in range(len(res.joint_names)):
        if res.locked[:, j].any():
            axs[3].step(res.t, res.locked[:, j] + 0.03 * j, where="post",
                        label=res.joint_names[j])
    axs[3].set(ylabel="brake locked", xlabel="time t [s]", ylim=(-0.1, 1.2))
    axs[3].legend(loc="best", fontsize=7)
    kinds = list(dict.fromkeys(p.kind for p in run.executed))
    axs[0].set_title("phases: " + ", ".join(kinds) + " (shaded)", fontsize=8)
    return fig


def plot_stick(arm, run, *, count: int = 24):
    """Stick diagram of the motion: postures (darker = later; grey while every brake is
    locked), the tip path, start and goal."""
    res = run.result
    times, frames = stick_frames(arm, res, count=count)
    fig, ax = subplots(figsize=(5.5, 5.5), layout="constrained")
    t_end = times[-1] if times[-1] > 0 else 1.0
    braked = list(arm.actuation.brakes)
    for tk, pts in zip(times, frames, strict=True):
        k = int(np.searchsorted(res.t, tk))
        k = min(k, len(res.t) - 1)
        all_locked = bool(res.locked[k, braked].all()) if braked else True
        colour = "0.55" if all_locked else "#1f4e9c"
        alpha = 0.25 + 0.75 * tk / t_end
        ax.plot(pts[:, 0], pts[:, 1], "-", color=colour, alpha=alpha, lw=1.0)
        ax.plot(pts[1:, 0], pts[1:, 1], "o", color=colour, alpha=alpha, ms=2.5)
    ax.plot(res.coord("x"), res.coord("y"), "k-", lw=0.8, label="tip path")
    ax.plot(*res.p[0, :2], "go", label="start")
    ax.plot(*run.plan.goal, "r*", ms=10, label="goal")
    ax.plot([0], [0], "ks", ms=5)
    ax.set(xlabel="x [m]", ylabel="y [m]", title="stick diagram (blue: a brake released)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=7)
    return fig


def save(fig, path_stem) -> list:
    """Save as PNG and SVG (atomic writes) and close; returns the paths."""
    p = Path(path_stem)
    return save_figure(fig, p.parent, p.name)
