"""Figures of the experiments, drawn like a paper's: units on every axis, references dashed,
responses solid, one colour per inverse-kinematics branch.

Each :class:`~passivearm.experiments.ExperimentResult` is drawn by the plotter registered for
its ``kind`` (:data:`PLOTTERS`); a plotter takes the result and returns a list of
``(figure name, matplotlib Figure)``. Add one with :func:`register_plotter`. The figures are
plain :class:`matplotlib.figure.Figure` objects (:func:`passivearm.report.output.subplots`):
no pyplot, no ``matplotlib.use``, no display needed, and importing this module leaves the
user's backend alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from passivearm.errors import ConfigError
from passivearm.report.canvas import subplots
from passivearm.sim.result import coordinate_unit as _unit

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

#: kind -> plotter(result) -> [(name, Figure)]
PLOTTERS: dict[str, Callable] = {}

#: colours of the runs, in order (psi_pos, psi_neg, ...)
COLOURS = ("#1f4e9c", "#c0392b", "#2e8b57", "#8e44ad", "#d35400", "#555555")

STYLE: dict[RcKeyType, Any] = {
    "font.family": "serif",
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.top": True,
    "ytick.right": True,
    "axes.grid": True,
    "grid.alpha": 0.25,
    "lines.linewidth": 1.3,
    "svg.fonttype": "none",
}


def register_plotter(kind: str):
    """Decorator: draw results of ``kind`` with ``f(result) -> [(name, Figure)]``."""

    def deco(f):
        PLOTTERS[kind] = f
        return f

    return deco


def figures_for(result) -> list[tuple[str, Figure]]:
    """Every figure of ``result``, drawn by the plotter of its kind; a result of an unknown
    kind falls back to ``"timeseries"`` if it has runs."""
    kind = result.kind if result.kind in PLOTTERS else "timeseries"
    if kind == "timeseries" and not result.runs:
        raise ConfigError(f"experiment {result.name!r} has kind {result.kind!r}, which no "
                          "plotter draws, and no runs; register a plotter for it")
    with matplotlib.rc_context(STYLE):
        return PLOTTERS[kind](result)


def _label(run, info):
    psi = info.get("psi0_deg") if info else None
    base = run.replace("_", " ")
    if psi is not None:
        return f"{base} ($\\psi_0$ = {psi:+.2f}$^\\circ$)"
    return base


def _runs(result):
    info = result.data.get("run_info", {})
    return [(run, sim, info.get(run, {}), COLOURS[i % len(COLOURS)])
            for i, (run, sim) in enumerate(result.runs.items())]


def _mark_stop(ax, sim, colour):
    if sim.t.size and sim.meta.get("duration") and sim.t[-1] < sim.meta["duration"] - 1e-9:
        ax.axvline(sim.t[-1], color=colour, ls=":", lw=0.9)


def _group_by_controlled(result):
    groups: dict[str, list] = {}
    for item in _runs(result):
        groups.setdefault(item[2].get("controlled", item[1].controlled[0]), []).append(item)
    return groups


# -- step responses (Fig. 4) ---------------------------------------------------------------
@register_plotter("step")
def plot_step(result) -> list[tuple[str, Figure]]:
    """Controlled component with its target (dashed), compensating component, torque, and the
    tip's path in the plane; one figure per controlled component."""
    out = []
    groups = _group_by_controlled(result)
    for controlled, items in groups.items():
        comp = items[0][2].get("compensating", "x" if controlled == "y" else "y")
        fig, axs = subplots(2, 2, figsize=(7.2, 5.0), layout="constrained")
        a_y, a_x, a_tau, a_path = axs.ravel()
        for run, sim, info, col in items:
            lab = _label(run, info)
            a_y.plot(sim.t, sim.coord(controlled), color=col, label=lab)
            a_x.plot(sim.t, sim.coord(comp), color=col, label=lab)
            a_tau.plot(sim.t, sim.tau[:, 0], color=col, label=lab)
            a_path.plot(sim.coord("x"), sim.coord("y"), color=col, label=lab)
            a_path.plot(sim.coord("x")[0], sim.coord("y")[0], "o", color=col, ms=4)
            for ax in (a_y, a_x, a_tau):
                _mark_stop(ax, sim, col)
        target = items[0][2].get("target")
        if target is not None:
            t_end = max(s.t[-1] for _, s, _, _ in items)
            a_y.plot([0, t_end], [target, target], "k--", lw=1.0, label="target")
            if controlled == "y":
                a_path.axhline(target, color="k", ls="--", lw=1.0)
            else:
                a_path.axvline(target, color="k", ls="--", lw=1.0)
        a_y.set(xlabel="time t [s]", ylabel=f"controlled {controlled} [{_unit(controlled)}]",
                title=f"controlled component {controlled}")
        a_x.set(xlabel="time t [s]", ylabel=f"compensating {comp} [{_unit(comp)}]",
                title=f"compensating component {comp}")
        a_tau.set(xlabel="time t [s]", ylabel=r"motor torque $\tau$ [N m]",
                  title="joint 1 torque")
        a_path.set(xlabel="tip x [m]", ylabel="tip y [m]", title="tip path (o = start)")
        a_path.set_aspect("equal", adjustable="datalim")
        a_y.legend(loc="best")
        head = result.heading
        fig.suptitle(result.caption if len(groups) == 1 else
                     f"{head}: {controlled} controlled, {comp} compensating", fontsize=8,
                     wrap=True)
        name = result.name if len(groups) == 1 else f"{result.name}_{controlled}"
        out.append((name, fig))
    return out


# -- tracking (Fig. 5) ---------------------------------------------------------------------
@register_plotter("tracking")
def plot_tracking(result) -> list[tuple[str, Figure]]:
    """Controlled component and reference (dashed), tracking error, compensating component
    and torque; dotted vertical lines at the start and the reversal of the reference."""
    events = result.params.get("events_s", [])
    out = []
    for controlled, items in _group_by_controlled(result).items():
        comp = items[0][2].get("compensating", "x" if controlled == "y" else "y")
        fig, axs = subplots(2, 2, figsize=(7.2, 5.0), layout="constrained")
        a_y, a_e, a_x, a_tau = axs.ravel()
        for run, sim, info, col in items:
            lab = _label(run, info)
            y = sim.coord(controlled)
            ref = sim.ref[:, sim.controlled.index(controlled)]
            a_y.plot(sim.t, y, color=col, label=lab)
            a_e.plot(sim.t, (y - ref) * 1e3, color=col, label=lab)
            a_x.plot(sim.t, sim.coord(comp), color=col, label=lab)
            a_tau.plot(sim.t, sim.tau[:, 0], color=col, label=lab)
        sim0 = items[0][1]
        a_y.plot(sim0.t, sim0.ref[:, sim0.controlled.index(controlled)], "k--", lw=1.0,
                 label="reference")
        names = ("start", "reversal", "end")
        for ax in (a_y, a_e, a_x, a_tau):
            for k, te in enumerate(events[:2]):
                ax.axvline(te, color="0.35", ls=":", lw=0.9)
                if ax is a_y:
                    ax.annotate(names[k], (te, 1.0), xycoords=("data", "axes fraction"),
                                xytext=(2, -10), textcoords="offset points", fontsize=7,
                                color="0.3")
        a_y.set(xlabel="time t [s]", ylabel=f"controlled {controlled} [{_unit(controlled)}]",
                title=f"controlled component {controlled} and reference")
        a_e.set(xlabel="time t [s]", ylabel=f"error {controlled} - {controlled}$_d$ [mm]",
                title="tracking error")
        a_x.set(xlabel="time t [s]", ylabel=f"compensating {comp} [{_unit(comp)}]",
                title=f"compensating component {comp}")
        a_tau.set(xlabel="time t [s]", ylabel=r"motor torque $\tau$ [N m]",
                  title="joint 1 torque")
        a_y.legend(loc="lower center", fontsize=7)
        fig.suptitle(result.caption, fontsize=8, wrap=True)
        out.append((result.name, fig))
    return out


# -- stick diagram (Fig. 6) ----------------------------------------------------------------
@register_plotter("stick")
def plot_stick(result) -> list[tuple[str, Figure]]:
    """Arm postures at regular intervals (grey while a brake is locked, coloured while
    released, darker = later; the legend says so), the tip path, and y(t) against its
    reference (dashed)."""
    sticks = result.data.get("sticks", {})
    t_rel = result.params.get("release_time_s")
    items = _runs(result)
    ncol = max(1, len(items))
    fig, axs = subplots(2, ncol, figsize=(3.7 * ncol, 6.2), layout="constrained",
                            squeeze=False, height_ratios=(1.6, 1.0))
    for c, (run, sim, info, col) in enumerate(items):
        ax = axs[0, c]
        times, frames = sticks[run]
        t_end = times[-1] if len(times) else 1.0
        braked = sim.locked.any(axis=0)
        seen = set()
        for tk, pts in zip(times, frames, strict=True):
            frac = 0.25 + 0.75 * (tk / t_end if t_end > 0 else 1.0)
            k = min(int(np.searchsorted(sim.t, tk - 1e-12)), len(sim.t) - 1)
            released = not (braked.any() and sim.locked[k, braked].any())
            seen.add(released)
            colour = col if released else "0.6"
            ax.plot(pts[:, 0], pts[:, 1], "-", color=colour, alpha=frac, lw=1.0)
            ax.plot(pts[1:, 0], pts[1:, 1], "o", color=colour, alpha=frac, ms=2.5)
        ax.plot(sim.coord("x"), sim.coord("y"), "-", color="k", lw=0.8, label="tip path")
        ax.plot([0], [0], "ks", ms=5)
        ax.set(xlabel="x [m]", ylabel="y [m]", title=_label(run, info))
        ax.set_aspect("equal", adjustable="datalim")
        from matplotlib.lines import Line2D

        handles = [Line2D([], [], color="0.6", marker="o", ms=2.5, lw=1.0,
                          label="posture, brake locked (psi held)"),
                   Line2D([], [], color=col, marker="o", ms=2.5, lw=1.0,
                          label="posture, brake released"),
                   Line2D([], [], color="k", lw=0.8, label="tip path"),
                   Line2D([], [], color="k", marker="s", ms=5, ls="none",
                          label="joint 1 (base)")]
        if True not in seen:
            handles.pop(1)
        if False not in seen:
            handles.pop(0)
        ax.legend(handles=handles, loc="best", fontsize=7,
                  title="fainter = earlier", title_fontsize=7)
        ay = axs[1, c]
        ay.plot(sim.t, sim.coord("y"), color=col, label="y")
        ay.plot(sim.t, sim.ref[:, 0], "k--", lw=1.0, label="y$_d$ (after release)")
        if t_rel is not None:
            ay.axvline(t_rel, color="0.35", ls=":", lw=0.9)
            ay.annotate("brake released", (t_rel, 0.02), xycoords=("data", "axes fraction"),
                        xytext=(3, 0), textcoords="offset points", fontsize=7, color="0.3")
        ay.set(xlabel="time t [s]", ylabel="tip y [m]", title="controlled component y")
        ay.legend(loc="upper left", fontsize=7)
    fig.suptitle(result.caption, fontsize=8, wrap=True)
    return [(result.name, fig)]


# -- singularity maps (Fig. 7) -------------------------------------------------------------
@register_plotter("singularity_map")
def plot_singularity_map(result) -> list[tuple[str, Figure]]:
    """One panel per (controlled component, branch): the measure in colour (-1..1), its zero
    set (black), the closed-form set (dashed white over black), the workspace boundary and
    the initial posture (star)."""
    maps = result.data["maps"]
    controlled = list(dict.fromkeys(m["controlled"] for m in maps))
    branches = list(dict.fromkeys(m["branch"] for m in maps))
    fig, axs = subplots(len(controlled), len(branches),
                            figsize=(3.3 * len(branches) + 0.8, 3.1 * len(controlled)),
                            layout="constrained", squeeze=False)
    start = result.data.get("start")
    mesh = None
    for m in maps:
        ax = axs[controlled.index(m["controlled"]), branches.index(m["branch"])]
        X, Y = np.meshgrid(m["xs"], m["ys"])
        mesh = ax.pcolormesh(X, Y, np.ma.masked_invalid(m["measure"]), cmap="RdBu_r",
                             vmin=-1, vmax=1, shading="auto", rasterized=True)
        mu = np.where(np.isfinite(m["measure"]), m["measure"], np.nan)
        res = np.where(np.isfinite(m["residual"]), m["residual"], np.nan)
        ax.contour(X, Y, mu, levels=[0.0], colors="k", linewidths=1.6)
        ax.contour(X, Y, res, levels=[0.0], colors="w", linewidths=0.9, linestyles="--")
        reach = float(np.nanmax(np.hypot(X, Y)[np.isfinite(m["measure"])]))
        th = np.linspace(0, 2 * math.pi, 200)
        ax.plot(reach * np.cos(th), reach * np.sin(th), color="0.4", lw=0.7)
        if start is not None:
            ax.plot(*start, marker="*", color="gold", mec="k", ms=11, ls="none",
                    label="initial posture")
        ax.plot([0], [0], "k+", ms=6)
        for path in result.data.get("paths", []):
            if path["controlled"] == m["controlled"] and path["branch"] == m["branch"]:
                ax.plot(path["x"], path["y"], color="#1a9850", lw=1.4,
                        label=f"Fig. 4 step of {path['controlled']}")
                if np.isfinite(path.get("stopped_at", np.nan)):
                    ax.plot(path["x"][-1], path["y"][-1], "x", color="#1a9850", ms=8,
                            mew=2, label="stopped at the singularity")
        comp = "x" if m["controlled"] == "y" else "y"
        ax.set(xlabel="tip x [m]", ylabel="tip y [m]",
               title=(f"{m['controlled']} controlled, {comp} compensating, "
                      f"branch {m['branch']:+d}"))
        ax.set_aspect("equal")
    for ax in axs.ravel():
        if any(ln.get_label() == "stopped at the singularity" for ln in ax.get_lines()):
            ax.legend(loc="lower left", fontsize=7)
            break
    else:
        axs[0, 0].legend(loc="lower left", fontsize=7)
    if mesh is not None:
        fig.colorbar(mesh, ax=axs, shrink=0.8,
                     label=r"singularity measure $\mu$ = det of row-scaled [M$_p$; J$_y$]")
    fig.suptitle("Fig. 7: dynamic singularity (black: zero set of the measure; dashed white: "
                 "closed form of docs/method.md section 5)", fontsize=8)
    return [(result.name, fig)]


# -- generic time series ---------------------------------------------------------------------
@register_plotter("timeseries")
def plot_timeseries(result) -> list[tuple[str, Figure]]:
    """Every logged coordinate (its reference dashed: black when every run shares it), the
    motor torques and, only if some brake locks, the brake states of every run, against
    time. ``result.data["events"]`` [(t, label)] draws dotted vertical lines (e.g. the
    switches of the controlled coordinate, labelled at the top), ``result.data["intervals"]``
    [(t0, t1, label)] shades spans (e.g. where another coordinate is controlled); a run
    that ended before its duration (stopped at a dynamic singularity) is marked where it
    stopped."""
    items = _runs(result)
    coords = list(dict.fromkeys(c for _, s, _, _ in items for c in s.coord_names))
    braked_any = any(s.locked.any() for _, s, _, _ in items)
    nrow = len(coords) + 1 + int(braked_any)
    fig, axs = subplots(nrow, 1, figsize=(6.4, 1.7 * nrow), layout="constrained",
                            sharex=True, squeeze=False)
    axs = axs[:, 0]
    a_tau = axs[len(coords)]
    shared = {}
    for c in coords:
        refs = [(s.t, s.ref[:, s.controlled.index(c)]) for _, s, _, _ in items
                if c in s.controlled and np.isfinite(s.ref[:, s.controlled.index(c)]).any()]
        if len(refs) > 1:
            T, R = max(refs, key=lambda tr: tr[0].size)
            if all(np.allclose(r[np.isfinite(r)], np.interp(t, T, R)[np.isfinite(r)],
                               atol=1e-12) for t, r in refs):
                shared[c] = (T, R)
    for t0, t1, *_ in result.data.get("intervals", []):
        for ax in axs:
            ax.axvspan(t0, t1, color="#fdebd0", lw=0, zorder=0)
    for te, label in result.data.get("events", []):
        for ax in axs:
            ax.axvline(te, color="0.35", ls=":", lw=0.9)
        axs[0].annotate(label, (te, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(2, -10), textcoords="offset points", fontsize=7, color="0.3")
    for run, sim, info, col in items:
        lab = _label(run, info)
        for i, c in enumerate(coords):
            if c in sim.coord_names:
                axs[i].plot(sim.t, sim.coord(c), color=col, label=lab)
            if c in sim.controlled and c not in shared:
                axs[i].plot(sim.t, sim.ref[:, sim.controlled.index(c)], "--", color=col,
                            lw=1.0, label=f"{lab} reference")
        for k in range(sim.tau.shape[1]):
            a_tau.plot(sim.t, sim.tau[:, k], color=col, label=f"{lab} motor {k + 1}")
        stopped = bool(sim.t.size and sim.meta.get("duration")
                       and sim.t[-1] < sim.meta["duration"] - 1e-9)
        for ax in axs:
            _mark_stop(ax, sim, col)
        if stopped:
            axs[0].annotate(f"{lab} stops", (sim.t[-1], 0.5), xycoords=("data", "axes fraction"),
                            xytext=(-3, 0), textcoords="offset points", ha="right",
                            fontsize=7, color=col)
        if braked_any:
            braked = [j for j in range(len(sim.joint_names)) if sim.locked[:, j].any()]
            for k, j in enumerate(braked):
                # offset several joints slightly so that their steps stay distinguishable
                axs[-1].step(sim.t, sim.locked[:, j].astype(float) + 0.03 * k, where="post",
                             color=col, label=f"{lab} {sim.joint_names[j]}")
    for c, (T, R) in shared.items():
        i = coords.index(c)
        axs[i].plot(T, R, "k--", lw=1.0, label=f"reference {c}$_d$")
    for i, c in enumerate(coords):
        axs[i].set_ylabel(f"{c} [{_unit(c)}]")
        if any(c in s.controlled for _, s, _, _ in items) and i:
            axs[i].legend(loc="best", fontsize=7)
    a_tau.set_ylabel(r"$\tau$ [N m]")
    if braked_any:
        axs[-1].set(ylabel="brake locked [1]", ylim=(-0.1, 1.2))
        axs[-1].legend(loc="best", fontsize=7)
    axs[-1].set_xlabel("time t [s]")
    axs[0].legend(loc="best", fontsize=7)
    axs[0].set_title(result.caption, fontsize=8, wrap=True)
    return [(result.name, fig)]


# -- hardware-like Fig. 4 and its sensitivity study; robustness to model error ------------
@register_plotter("hardware")
def plot_hardware(result) -> list[tuple[str, Figure]]:
    """The steps (as :func:`plot_step`) and two maps of the steady-state error (log10 mm)
    against the passive joint's encoder counts and Coulomb friction, with the paper's values
    as contours."""
    out = plot_step(result)
    s = result.data.get("sensitivity")
    if not s:
        return out
    counts, F = np.asarray(s["counts_psi"]), np.asarray(s["coulomb_psi"])
    fig, axs = subplots(1, 2, figsize=(8.0, 3.6), layout="constrained")
    for ax, key, paper, lab in ((axs[0], "error_y", 0.14, "y step (Fig. 4a)"),
                                (axs[1], "error_x", 0.08, "x step (Fig. 4b)")):
        E = np.asarray(s[key], float) * 1e3
        with np.errstate(divide="ignore", invalid="ignore"):
            L = np.log10(E)
        im = ax.pcolormesh(np.arange(F.size), np.arange(counts.size), L, shading="nearest",
                           cmap="viridis")
        if np.nanmin(E) < paper < np.nanmax(E):
            ax.contour(np.arange(F.size), np.arange(counts.size), E, levels=[paper],
                       colors="w", linestyles="--")
        for i in range(counts.size):
            for j in range(F.size):
                if np.isfinite(E[i, j]):
                    ax.text(j, i, f"{E[i, j]:.2g}", ha="center", va="center", fontsize=6,
                            color="w")
        ax.set_xticks(np.arange(F.size), [f"{x:g}" for x in F])
        ax.set_yticks(np.arange(counts.size), [f"{x:.0f}" for x in counts])
        ax.set(xlabel="passive joint Coulomb friction [N m]",
               ylabel="passive joint encoder [counts/rev]",
               title=f"{lab}: steady-state error [mm]\n(dashed: paper {paper} mm)")
        fig.colorbar(im, ax=ax, label="log10 error [mm]")
    best = result.metrics.get("sensitivity_best")
    if best:
        for ax in axs:
            i = int(np.argmin(np.abs(counts - best["counts_psi"])))
            j = int(np.argmin(np.abs(F - best["coulomb_psi"])))
            ax.plot(j, i, "r*", ms=12)
    fig.suptitle("Sensitivity of the hardware-like Fig. 4 (psi_pos); red star: closest to "
                 "both paper numbers; all hardware values this project's choice", fontsize=8)
    out.append((f"{result.name}_sensitivity", fig))
    return out


@register_plotter("robustness")
def plot_robustness(result) -> list[tuple[str, Figure]]:
    """Steady-state error (log) against the relative model error of each parameter, for the
    y and x steps; crosses mark unstable runs."""
    d = result.data["robustness"]
    f = (np.asarray(d["factors"]) - 1.0) * 100
    fig, axs = subplots(1, 2, figsize=(8.4, 3.8), layout="constrained", sharey=True)
    cmap = matplotlib.colormaps["tab10"]
    for ax, c in ((axs[0], "y"), (axs[1], "x")):
        E, ok = np.asarray(d[f"error_{c}"], float), np.asarray(d[f"stable_{c}"], bool)
        for i, p in enumerate(d["parameters"]):
            col = cmap(i % 10)
            ax.semilogy(f, np.where(np.isfinite(E[i]), E[i] * 1e3, np.nan), "o-", ms=3,
                        color=col, label=p)
            bad = ~ok[i]
            if bad.any():
                ax.semilogy(f[bad], np.full(bad.sum(), 1.0), "x", color=col, ms=7)
        ax.axhline(0.14 if c == "y" else 0.08, color="k", ls="--", lw=1,
                   label="paper (hardware)")
        ax.set(xlabel="plant parameter error relative to the model [%]",
               ylabel="steady-state error [mm]",
               title=f"{c} step (Fig. 4{'a' if c == 'y' else 'b'}), psi_pos")
    axs[1].legend(fontsize=6, loc="best")
    fig.suptitle("Robustness to model error (x at 1 mm: unstable or not settled)", fontsize=8)
    return [(result.name, fig)]
