"""Results of a sweep as files: ``results.csv`` (one row per rollout), ``summary.json``
(success rate per controller, perturbation and size; robustness scores; the point-to-point
workspace map) and ``report.html`` (one self-contained page, plots as inline PNGs).

    success rate(c, p, s) = passed / rollouts of cell (c, p, s)
    score(c)              = passed / rollouts over every perturbed cell of c
"""

from __future__ import annotations

import base64
import io
import json
import math

import numpy as np

from passivearm.robustness.chunks import STATUS_NAMES
from passivearm.robustness.spec import CONTROLLERS, PERTURBATIONS
from passivearm.safetext import csv_row, html_text
from passivearm.sim.result import atomic_write

COLUMNS = ("controller", "perturbation", "size", "sample", "success", "error", "peak_torque",
           "status", "time", "compiled", "goal_x", "goal_y", "chunk")


def cells(rows) -> list[dict]:
    """Success rate per (controller, perturbation, size), in sweep order."""
    acc: dict[tuple, dict] = {}
    for r in rows:
        if r["perturbation"] == "workspace":
            continue
        k = (r["controller"], r["perturbation"], r["size"])
        a = acc.setdefault(k, {"controller": k[0], "perturbation": k[1], "size": k[2],
                               "n": 0, "passed": 0, "compiled": r["compiled"],
                               "status": {}})
        a["n"] += 1
        a["passed"] += int(r["success"])
        name = STATUS_NAMES[r["status"]]
        a["status"][name] = a["status"].get(name, 0) + 1
    for a in acc.values():
        a["rate"] = a["passed"] / a["n"]
    return list(acc.values())


def workspace_map(rows) -> list[dict]:
    return [{"goal": [r["goal_x"], r["goal_y"]], "success": r["success"],
             "time_to_goal": r["time"], "error": r["error"], "status": STATUS_NAMES[r["status"]]}
            for r in rows if r["perturbation"] == "workspace"]


def summary(res) -> dict:
    spec = res.spec
    return {
        "controllers": {c: CONTROLLERS[c].as_dict() for c in spec.controllers},
        "perturbations": {p: {"unit": PERTURBATIONS[p].unit, "sizes": list(spec.sizes_of(p)),
                              "description": PERTURBATIONS[p].description,
                              "only": PERTURBATIONS[p].only}
                          for p in spec.perturbations},
        "seed": spec.seed, "quick": spec.quick, "criteria": vars(spec.criteria),
        "rollouts": len(res.rows), "chunks_computed": res.computed,
        "chunks_from_store": res.stored, "wall_s": res.wall, "timings": res.timings,
        "scores": res.scores, "cells": cells(res.rows), "workspace": workspace_map(res.rows),
    }


def _fmt(v):
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode()


def figures(res) -> dict:
    """{name: base64 PNG}: success rate against size per perturbation, the scores, and the
    workspace map."""
    from matplotlib.figure import Figure

    def subplots(nrows=1, ncols=1, *, figsize, **kw):
        # a Figure no backend manages (no pyplot, no matplotlib.use): savefig renders with Agg
        fig = Figure(figsize=figsize)
        return fig, fig.subplots(nrows, ncols, **kw)

    out = {}
    cs = cells(res.rows)
    perts = [p for p in res.spec.perturbations if any(c["perturbation"] == p for c in cs)]
    nom = {c["controller"]: c["rate"] for c in cs if c["perturbation"] == "nominal"}
    colour = {c: f"C{i}" for i, c in enumerate(CONTROLLERS)}
    if perts:
        ncol = 4
        nrow = math.ceil(len(perts) / ncol)
        fig, axes = subplots(nrow, ncol, figsize=(3.4 * ncol, 2.6 * nrow), squeeze=False)
        for ax, p in zip(axes.flat, perts, strict=False):
            for ctrl in res.spec.controllers:
                pts = sorted((c["size"], c["rate"]) for c in cs
                             if c["perturbation"] == p and c["controller"] == ctrl)
                if not pts:
                    continue
                x, y = zip(*pts, strict=True)
                ax.plot(x, y, "o-", label=ctrl, ms=4, color=colour[ctrl])
                if ctrl in nom:  # the nominal cell's rate, for reference
                    ax.axhline(nom[ctrl], ls=":", lw=1, color=colour[ctrl])
            unit = PERTURBATIONS[p].unit
            pos = [c["size"] for c in cs if c["perturbation"] == p]
            if pos and min(pos) > 0 and max(pos) / min(pos) > 20:
                ax.set_xscale("log")
            ax.set_title(p, fontsize=9)
            ax.set_xlabel(f"size ({unit})", fontsize=8)
            ax.set_ylim(-0.05, 1.05)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        for ax in list(axes.flat)[len(perts):]:
            ax.axis("off")
        axes[0, 0].set_ylabel("success rate", fontsize=8)
        handles, labels = axes.flat[0].get_legend_handles_labels()
        for ax in axes.flat:
            h, lab = ax.get_legend_handles_labels()
            if len(lab) > len(labels):
                handles, labels = h, lab
        fig.legend(handles, labels, loc="upper center", ncol=len(labels), fontsize=8,
                   bbox_to_anchor=(0.5, 1.02))
        fig.tight_layout(rect=(0, 0, 1, 0.97))
        out["rates"] = _png(fig)
    sc = {c: v for c, v in res.scores.items() if not math.isnan(v)}
    if sc:
        fig, ax = subplots(figsize=(5.5, 2.6))
        ax.barh(list(sc), list(sc.values()), color="#4c72b0")
        ax.set_xlim(0, 1)
        ax.set_xlabel("robustness score (fraction of the perturbed rollouts passed)")
        for i, v in enumerate(sc.values()):
            ax.text(min(v + 0.01, 0.9), i, f"{v:.2f}", va="center", fontsize=8)
        out["scores"] = _png(fig)
    ws = workspace_map(res.rows)
    if ws:
        from matplotlib.patches import Circle

        fig, ax = subplots(figsize=(5.5, 4.2))
        g = np.array([w["goal"] for w in ws])
        ok = np.array([w["success"] for w in ws])
        t = np.array([w["time_to_goal"] for w in ws])
        ax.add_patch(Circle((0, 0), 0.6, fill=False, ls="--", color="0.6"))
        if ok.any():
            s = ax.scatter(g[ok, 0], g[ok, 1], c=t[ok], cmap="viridis", s=70,
                           edgecolors="k", label="reached (colour: time to goal)")
            fig.colorbar(s, ax=ax, label="time to goal (s)")
        if (~ok).any():
            ax.scatter(g[~ok, 0], g[~ok, 1], marker="x", color="red", s=70, label="failed")
        st = CONTROLLERS["ptp"].start
        ax.plot(*st, "k^", ms=9, label="start")
        ax.set_aspect("equal")
        ax.set_xlim(-0.65, 0.65)
        ax.set_ylim(-0.2, 0.65)
        ax.set_xlabel("goal x (m)")
        ax.set_ylabel("goal y (m)")
        ax.legend(fontsize=7, loc="lower left")
        out["workspace"] = _png(fig)
    return out


_CSS = ("body{font-family:Georgia,serif;max-width:64rem;margin:2rem auto;padding:0 1rem;"
        "color:#222}table{border-collapse:collapse;font-size:.85rem;margin:.8rem 0}"
        "th,td{border:1px solid #bbb;padding:.2rem .45rem;text-align:right}"
        "th:first-child,td:first-child{text-align:left}thead th{background:#f0f0f0}"
        "img{max-width:100%}.note{background:#fff8e5;border-left:4px solid #e0a800;"
        "padding:.4rem .8rem}")


def html_report(res, figs) -> str:
    e = html_text
    s = summary(res)
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>passivearm robustness"
             f"</title><style>{_CSS}</style></head><body><h1>Robustness benchmark</h1>",
             f"<p>{len(res.rows)} rollouts, seed {res.spec.seed}"
             f"{' (quick sweep)' if res.spec.quick else ''}; paper's arm, motor limit 30 N m, "
             "1 kHz control. Success: the controlled coordinate within "
             f"{res.spec.criteria.tol:g} (m or rad) of its target at the end, torque below "
             "its limit, no singularity stop; point-to-point: the tip within "
             f"{res.spec.criteria.tol:g} m of the goal with every joint slower than "
             f"{res.spec.criteria.rest_speed:g} rad/s (docs/robustness.md).</p>",
             "<h2>Robustness score</h2><table><thead><tr><th>controller</th><th>score</th>"
             "<th>nominal</th><th>task</th></tr></thead><tbody>"]
    nom = {c["controller"]: c for c in s["cells"] if c["perturbation"] == "nominal"}
    for c, v in res.scores.items():
        n = nom.get(c)
        nt = "" if n is None else f"{n['passed']}/{n['n']}"
        parts.append(f"<tr><td>{e(c)}</td><td>{v:.3f}</td><td>{nt}</td>"
                     f"<td style='text-align:left'>{e(CONTROLLERS[c].description)}</td></tr>")
    parts.append("</tbody></table>")
    if "scores" in figs:
        parts.append(f"<img alt='scores' src='data:image/png;base64,{figs['scores']}'>")
    if "rates" in figs:
        parts.append("<h2>Success rate against perturbation size</h2><p>Dotted: the "
                     "controller's nominal rate (no perturbation).</p>"
                     f"<img alt='success rates' src='data:image/png;base64,{figs['rates']}'>")
    parts.append("<h2>Cells</h2><table><thead><tr><th>controller</th><th>perturbation</th>"
                 "<th>size</th><th>passed</th><th>engine</th><th>failures</th></tr></thead>"
                 "<tbody>")
    for c in s["cells"]:
        fails = ", ".join(f"{k}: {v}" for k, v in c["status"].items() if k != "ok")
        unit = PERTURBATIONS[c["perturbation"]].unit if c["perturbation"] in PERTURBATIONS \
            else ""
        parts.append(f"<tr><td>{e(c['controller'])}</td><td>{e(c['perturbation'])}</td>"
                     f"<td>{c['size']:g} {e(unit)}</td><td>{c['passed']}/{c['n']}</td>"
                     f"<td>{'compiled' if c['compiled'] else 'readable'}</td>"
                     f"<td>{e(fails)}</td></tr>")
    parts.append("</tbody></table>")
    if "workspace" in figs:
        ok = sum(w["success"] for w in s["workspace"])
        parts.append(f"<h2>Point-to-point workspace map</h2><p>{ok}/{len(s['workspace'])} "
                     "goals reached from the start posture, nominal conditions.</p>"
                     f"<img alt='workspace' src='data:image/png;base64,{figs['workspace']}'>")
    parts.append("</body></html>")
    return "\n".join(parts)


#: the report's files, in the order of write_report's keys csv, json, html
REPORT_FILES = ("results.csv", "summary.json", "report.html")


def write_report(res) -> dict:
    """Write results.csv, summary.json and report.html to ``res.out`` as one output set
    (:class:`passivearm.outdir.OutputSet`: a file of the user's under one of these names is
    never replaced); returns {name: path}."""
    from passivearm.outdir import OutputSet

    out = res.out

    def csv_write(f):
        f.write(csv_row(COLUMNS))
        for r in res.rows:
            f.write(csv_row([_fmt(r.get(k, "")) for k in COLUMNS]))

    names = dict(zip(("csv", "json", "html"), REPORT_FILES, strict=True))
    with OutputSet(out, expect=names.values()) as outs:
        atomic_write(outs.stage / names["csv"], csv_write)
        atomic_write(outs.stage / names["json"], lambda f: json.dump(summary(res), f, indent=1,
                                                                     default=float))
        atomic_write(outs.stage / names["html"], lambda f: f.write(html_report(res,
                                                                               figures(res))))
        outs.commit(summary="report.html")
    return {k: out / n for k, n in names.items()}


__all__ = ["cells", "figures", "summary", "workspace_map", "write_report"]
