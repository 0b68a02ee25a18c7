"""The report page of ``passivearm benchmark realaigym``: ``report.html`` beside
``summary.json``, the run's criteria and scores beside the published best entries
(:data:`~passivearm.realaigym.score.PUBLISHED_BEST`), and the whole published v2 table of the
system (``summary["published_table"]``, :func:`~passivearm.realaigym.score.published_table`:
every entry's criteria or robustness tests) with the run ranked among them and the margin
score(run) - score(entry) of each. Every text from the summary is escaped with
:func:`passivearm.safetext.html_text`; the page has no script."""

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


#: (column, header) of the published tables per board; the robustness tests in %
_TABLE = {
    "performance": (("swingup_time", "t_su (s)", 2), ("energy", "energy", 2),
                    ("torque_cost", "τ cost", 2), ("torque_smoothness", "τ smooth", 3),
                    ("velocity_cost", "vel. cost", 2)),
    "robustness": (("model", "model %", 1), ("velocity_noise", "vel. noise %", 1),
                   ("torque_noise", "τ noise %", 1), ("torque_response", "τ response %", 1),
                   ("delay", "delay %", 1), ("perturbation", "perturb. %", 1)),
}


def _published_table(board: str, entries: list, mine: dict | None, ctrl: str,
                     note: str) -> str:
    """One board's published table (module doc) with the run's row ``mine`` ({column:
    value}, the tests as rates 0..1) inserted by score, or None (no run on that board)."""
    h = html_text
    cols = _TABLE[board]
    rows = [(float(e["score"]), False, e) for e in entries]
    if mine is not None:
        rows.append((float(mine["score"]), True, mine))
    rows.sort(key=lambda r: -r[0])
    head = ("<tr><th>#</th><th>controller</th>"
            + "".join(f"<th>{h(label)}</th>" for _, label, _ in cols)
            + f"<th>score</th><th>margin of {h(ctrl)}</th></tr>")
    body = []
    for rank, (score, is_mine, e) in enumerate(rows, 1):
        scale = 100.0 if is_mine and board == "robustness" else 1.0
        cells = "".join(f"<td>{_num(scale * e[k] if _finite(e.get(k)) else e.get(k), d)}"
                        "</td>" for k, _, d in cols)
        if is_mine:
            name = f"<b>passivearm {h(ctrl)}</b>{h(note)}"
            margin = ""
        else:
            name = h(e["controller"])
            margin = "" if mine is None else h(f"{float(mine['score']) - score:+.3f}")
        body.append(f"<tr><td>{rank}</td><td>{name}</td>{cells}<td>{_num(score)}</td>"
                    f"<td>{margin}</td></tr>")
    return f"<table>{head}{''.join(body)}</table>"


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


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
    table = ""
    pub = summary.get("published_table")
    if pub:
        mine = {"performance": {**crit, "score": summary["realai_score"]},
                "robustness": None if rob is None else {**rob, "score": rob["overall"]}}
        notes = {"performance": "", "robustness": rows[-1][2] if rob is not None else ""}
        for board in ("performance", "robustness"):
            if board in pub:
                table += (f"<h2>The published v2 table: {h(system)} {h(board)}</h2>"
                          + _published_table(board, pub[board], mine[board], ctrl,
                                             notes[board]))
    title = h(f"RealAIGym {system}: {ctrl}")
    return ("<!DOCTYPE html><html><head><meta charset=\"utf-8\">"
            f"<title>{title}</title></head><body><h1>{title}</h1>"
            f"<p>{h(summary['benchmark'])}</p>"
            "<h2>Scores beside the published best</h2><table><tr><th>board</th>"
            f"<th>{h(ctrl)}</th><th>published best</th><th>entry</th><th></th></tr>"
            f"{board}</table><h2>Criteria</h2><table><tr><th>criterion</th><th>value</th>"
            f"<th>unit</th></tr>{crows}</table>{tests}{table}</body></html>\n")
