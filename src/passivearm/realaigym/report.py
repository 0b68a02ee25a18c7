"""The report page of ``passivearm benchmark realaigym``: ``report.html`` beside
``summary.json``, the run's criteria and scores beside the published best entries
(:data:`~passivearm.realaigym.score.PUBLISHED_BEST`). Every text from the summary is escaped
with :func:`passivearm.safetext.html_text`; the page has no script."""

from __future__ import annotations

import math

from passivearm.safetext import html_text

_CRITERIA = (("swingup_time", "swing-up time", "s"), ("energy", "energy", "J"),
             ("torque_cost", "torque cost", "N² m² s"), ("torque_smoothness",
             "torque smoothness", "N m"), ("velocity_cost", "velocity cost", "rad²/s"),
             ("max_torque", "max torque", "N m"), ("integrated_torque", "integrated torque",
             "N m s"))


def _num(v, digits: int = 3) -> str:
    if isinstance(v, (int, float)) and math.isfinite(v):
        return f"{v:.{digits}f}"
    return html_text(v)


def _verdict(mine, best) -> str:
    d = mine - best
    return f"above by {d:.3f}" if d > 0 else f"below by {-d:.3f}"


def report_html(summary: dict) -> str:
    """The HTML page (str) of a ``summary.json`` dict (module doc)."""
    h = html_text
    system, ctrl = summary["system"], summary["controller"]
    best = summary["published_best"]
    rows = [("performance", summary["realai_score"], "")]
    rob = summary.get("robustness")
    if rob is not None:
        note = "" if rob.get("full_board") else f" (REDUCED sweep, {rob['runs']} runs)"
        rows.append(("robustness", rob["overall"], note))
    board = "".join(
        f"<tr><td>{h(k)}</td><td>{_num(v)}{h(note)}</td><td>{_num(best[k]['score'])}</td>"
        f"<td>{h(best[k]['controller'])}</td><td>{h(_verdict(v, best[k]['score']))}</td></tr>"
        for k, v, note in rows)
    crit = summary["criteria"]
    crows = "".join(f"<tr><td>{h(label)}</td><td>{_num(crit[k])}</td><td>{h(unit)}</td></tr>"
                    for k, label, unit in _CRITERIA if k in crit)
    tests = ""
    if rob is not None:
        tests = ("<h2>Robustness tests</h2><table><tr><th>test</th><th>score</th></tr>"
                 + "".join(f"<tr><td>{h(k)}</td><td>{_num(v)}</td></tr>"
                           for k, v in rob.items()
                           if k not in ("overall", "runs", "full_board", "seed"))
                 + f"</table><p>seed {h(rob.get('seed'))}</p>")
    title = h(f"RealAIGym {system}: {ctrl}")
    return ("<!DOCTYPE html><html><head><meta charset=\"utf-8\">"
            f"<title>{title}</title></head><body><h1>{title}</h1>"
            f"<p>{h(summary['benchmark'])}</p>"
            "<h2>Scores beside the published best</h2><table><tr><th>board</th>"
            f"<th>{h(ctrl)}</th><th>published best</th><th>entry</th><th></th></tr>"
            f"{board}</table><h2>Criteria</h2><table><tr><th>criterion</th><th>value</th>"
            f"<th>unit</th></tr>{crows}</table>{tests}</body></html>\n")
