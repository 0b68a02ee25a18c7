"""The self-contained HTML report of ``passivearm reproduce``.

One file, no server, no external resources: figures are inline base64 PNGs, the style is an
inline ``<style>``. It opens with the comparison with the paper (docs/method.md section 6), then
one section per experiment: figure, caption, metrics table, notes.
"""

from __future__ import annotations

import base64
import math
from pathlib import Path

from passivearm.safetext import html_text
from passivearm.sim.result import atomic_write

_CSS = """
body{font-family:Georgia,'Times New Roman',serif;max-width:60rem;margin:2rem auto;
padding:0 1rem;color:#222;line-height:1.45}
h1{font-size:1.6rem;margin-bottom:.2rem}h2{font-size:1.25rem;margin-top:2.4rem;
border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:.8rem 0;font-size:.88rem}
th,td{border:1px solid #bbb;padding:.25rem .5rem;text-align:right}
th:first-child,td:first-child{text-align:left}thead th{background:#f0f0f0}
figure{margin:1rem 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.9rem;color:#333;margin-top:.3rem}
.note{background:#fff8e5;border-left:4px solid #e0a800;padding:.4rem .8rem;margin:.6rem 0}
.meta{color:#555;font-size:.85rem}dt{font-weight:bold}dd{margin:0 0 .4rem 1.2rem}
code{font-size:.85rem}
figure.anim img{max-width:432px}.viewers{font-size:.9rem}
td.choice{background:#eef4ff;font-weight:bold}td.paper{color:#2a6f2a}
"""

#: how each metric is shown: (label, unit shown, scale from SI)
DISPLAY = {
    "settling_time": ("settling time (2 % band)", "s", 1.0),
    "steady_state_error": ("steady-state error", "mm", 1e3),
    "final_error": ("final error |e(T)|", "mm", 1e3),
    "overshoot": ("overshoot", "%", 100.0),
    "peak_torque": ("peak |torque|", "N m", 1.0),
    "compensating_travel": ("compensating coordinate: net travel", "mm", 1e3),
    "compensating_path": ("compensating coordinate: path length", "mm", 1e3),
    "max_tracking_error": ("max tracking error", "mm", 1e3),
    "tracking_error_away": ("max tracking error away from start/reversal", "mm", 1e3),
    "rms_tracking_error_away": ("rms tracking error away from start/reversal", "mm", 1e3),
    "stopped_at": ("stopped at a dynamic singularity at", "s", 1.0),
    "velocity_after_release": ("y velocity after release (fit)", "m/s", 1.0),
    "velocity_error_after_release": ("y velocity error after release", "m/s", 1.0),
    "tracking_error_after_release": ("max y tracking error after release", "mm", 1e3),
    "passive_joint_travel": ("passive joint travel |psi(T) - psi(0)|", "deg",
                             180.0 / math.pi),
    "zero_set_agreement": ("sign agreement of measure and closed form", "%", 100.0),
    "closed_form_residual_on_zero_set": ("max closed-form residual on the measure's zeros",
                                         "1", 1.0),
    "zero_points": ("zero crossings found on the grid", "", 1.0),
    "measure_at_start": ("measure at the initial posture", "1", 1.0),
    "min_abs_measure": ("min |singularity measure| along the run", "1", 1.0),
    "step_path_end_measure": ("measure at the end of the drawn Fig. 4 step path", "1", 1.0),
    "complementarity": ("min over |p| > 5 cm of max(|mu_y|, |mu_x|)", "1", 1.0),
    "counts_psi": ("encoder resolution of psi", "counts/rev", 1.0),
    "coulomb_psi": ("Coulomb friction on psi", "N m", 1.0),
    "steady_state_error_y": ("steady-state error of the y step", "mm", 1e3),
    "steady_state_error_x": ("steady-state error of the x step", "mm", 1e3),
    "worst_steady_state_error": ("worst steady-state error", "mm", 1e3),
    "stable_fraction": ("runs that settled", "%", 100.0),
    "time_to_goal": ("time to goal", "s", 1.0),
    "brake_cycles": ("brake releases", "", 1.0),
    "phases": ("executed phases", "", 1.0),
}

DEFINITIONS = [
    ("settling time (2 % band)", "the last time the controlled component is outside "
     "target +- 2 % of the step size, measured from the step; NaN if still outside at the end."),
    ("steady-state error", "max |y - y_d| over the last 0.2 s of the run."),
    ("compensating coordinate travel", "net: |x(T) - x(0)|; path length: sum of |x_{k+1} - "
     "x_k| over the samples (x is the uncontrolled, compensating component)."),
    ("tracking error away from start/reversal", "max |y - y_d| over the samples more than "
     "0.5 s after every jump of the commanded velocity (start, reversal, end)."),
    ("singularity measure", "mu = det of [M_p; J_y] with each row divided by its norm "
     "(dimensionless, -1..1), zero exactly on the dynamic singularity (docs/method.md section 5)."),
]


def _fmt(metric, value):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "&ndash;"
    if isinstance(value, str):
        return html_text(value)
    label, unit, scale = DISPLAY.get(metric, (metric, "", 1.0))
    v = float(value) * scale
    if metric == "zero_points":
        return f"{int(value)}"
    if unit == "s":
        return f"{v:.3f}"
    return f"{v:.3g}"


def _metric_label(metric):
    label, unit, _ = DISPLAY.get(metric, (metric.replace("_", " "), "", 1.0))
    return f"{html_text(label)} [{html_text(unit)}]" if unit else html_text(label)


def _metrics_table(result) -> str:
    if not result.metrics:
        return ""
    runs = list(result.metrics)
    metrics = list(dict.fromkeys(k for r in runs for k in result.metrics[r]))
    if all(math.isnan(result.metrics[r].get("stopped_at", math.nan)) for r in runs):
        metrics = [m for m in metrics if m != "stopped_at"]
    head = "".join(f"<th>{html_text(r)}</th>" for r in runs)
    rows = []
    for m in metrics:
        cells = "".join(f"<td>{_fmt(m, result.metrics[r].get(m))}</td>" for r in runs)
        rows.append(f"<tr><td>{_metric_label(m)}</td>{cells}</tr>")
    paper_rows = []
    for m in dict.fromkeys(k for r in runs for k in result.paper.get(r, {})):
        cells = "".join(f"<td>{_fmt(m, result.paper.get(r, {}).get(m))}</td>" for r in runs)
        paper_rows.append(f"<tr><td>paper (hardware): {_metric_label(m)}</td>{cells}</tr>")
    return (f"<table><thead><tr><th>metric</th>{head}</tr></thead><tbody>"
            + "".join(rows + paper_rows) + "</tbody></table>")


def _img(path: Path, alt: str, mime: str = "image/png") -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img src="data:{mime};base64,{data}" alt="{html_text(alt)}">'


def _motion(r) -> str:
    """The experiment's inline animation and the links to its runs' viewers."""
    parts = []
    anim = r.data.get("animation")
    if anim and Path(anim["path"]).is_file():
        img = _img(anim["path"], f"{r.name} animation", "image/gif")
        parts.append(f"<figure class='anim'>{img}"
                     f"<figcaption>Animation of run {html_text(anim['run'])} (file "
                     f"{html_text(Path(anim['path']).name)}): blue discs are motors, "
                     "orange rings passive joints, a red square a locked brake; green, the "
                     "tip's path; gold, the target.</figcaption></figure>")
    viewers = r.data.get("viewers") or {}
    if viewers:
        links = ", ".join(f"<a href='{html_text(Path(p).name)}'>{html_text(run)}</a>"
                          for run, p in viewers.items())
        parts.append(f"<p class='viewers'>Interactive viewer (time slider, play, linked "
                     f"plots; opens from the output folder): {links}</p>")
    return "".join(parts)


def _comparison(results) -> str:
    by = {r.name: r for r in results}
    rows = []
    for fig, name, ctrl in (("Fig. 4(a): y &rarr; 0.05 m", "fig4a", "y"),
                            ("Fig. 4(b): x &rarr; 0.45 m", "fig4b", "x")):
        r = by.get(name)
        if r is None:
            continue
        real = by.get("fig4_hardware")
        for run, m in r.metrics.items():
            paper = r.paper.get(run, {}).get("steady_state_error")
            rm = real.metrics.get(f"{ctrl}_{run}", {}) if real else {}
            rows.append(
                f"<tr><td>{fig}, {html_text(run)}</td>"
                f"<td>{_fmt('steady_state_error', paper)}</td>"
                f"<td>{_fmt('steady_state_error', m.get('steady_state_error'))}</td>"
                f"<td>{_fmt('steady_state_error', rm.get('steady_state_error'))}</td>"
                f"<td>{_fmt('settling_time', m.get('settling_time'))}</td>"
                f"<td>{_fmt('peak_torque', m.get('peak_torque'))}</td>"
                f"<td>{_fmt('compensating_travel', m.get('compensating_travel'))}</td>"
                f"<td>{_fmt('compensating_path', m.get('compensating_path'))}</td></tr>")
    if not rows:
        return ""
    return (
        "<h2 id='comparison'>The paper beside the simulation</h2>"
        "<table><thead><tr><th>experiment, IK branch</th>"
        "<th>paper (hardware): steady-state error [mm]</th>"
        "<th>simulation (ideal): steady-state error [mm]</th>"
        "<th>simulation (hardware-like): steady-state error [mm]</th>"
        "<th>settling time, 2 % [s]</th><th>peak |torque| [N m]</th>"
        "<th>compensating net travel [mm]</th><th>compensating path [mm]</th></tr></thead>"
        "<tbody>" + "".join(rows) + "</tbody></table>"
        "<p class='note'>The ideal simulation has a perfect model, exact joint sensing and no "
        "friction the controller does not know, so its steady-state error is many orders of "
        "magnitude below the hardware's: it shows the control law is exact, not what a real "
        "arm achieves. The <em>hardware-like</em> column runs the same steps through this "
        "project's model of the prototype (encoders, friction with stiction, current-loop "
        "lag, a one-sample delay; every value this project's choice, listed in its section), "
        "and its sensitivity study says where the paper's two numbers are matched.</p>")


PAPER = "the paper"
CHOICE = "this project's choice"


def _fmt_list(v, unit="") -> str:
    vals = v if isinstance(v, (list, tuple)) else [v]
    text = ", ".join(f"{float(x):g}" for x in vals)
    return f"({text})" if len(vals) > 1 else text + (f" {unit}" if unit else "")


def settings_rows(results) -> list[tuple[str, str, str]]:
    """(setting, value, source) of every value the runs used, source :data:`PAPER` or
    :data:`CHOICE`: what the paper specifies (the arm, the start posture, the step targets)
    and what this project chose because the paper does not give it (gains, control period,
    horizons, the Fig. 5 and Fig. 6 trajectories, the extra experiments' postures)."""
    by = {r.name: r for r in results}
    rows = [("arm: m1, m2, L, J_M, D1", "2.0 kg, 1.0 kg, 0.3 m, 0.24 kg m^2, 2.2 N m s/rad",
             PAPER)]
    step = by.get("fig4a") or by.get("fig4b") or by.get("fig5a") or by.get("fig6")
    if step is not None:
        p = step.params
        rows.append(("start posture of Figs. 4-7 (tip x, y), at rest",
                     _fmt_list(p.get("start_m", [0.4, 0.0])) + " m", PAPER))
        rows.append(("inverse-kinematics branch of the start",
                     "both (psi = +96.38 and -96.38 deg): the paper does not say which", CHOICE))
        if "kp" in p:
            rows.append(("PID gains of eq (9) (every pole of eq (10) at -10 rad/s)",
                         f"K_p = {_fmt_list(p['kp'])} 1/s^2, K_v = {_fmt_list(p['kv'])} 1/s, "
                         f"K_i = {_fmt_list(p['ki'])} 1/s^3 (the paper does not report its "
                         "gains)", CHOICE))
        if "dt_control_s" in p:
            rows.append(("control period, integrator",
                         f"{p['dt_control_s'] * 1e3:g} ms sample and hold, RK4", CHOICE))
    for name, label in (("fig4a", "Fig. 4(a) step target"), ("fig4b", "Fig. 4(b) step target")):
        r = by.get(name)
        if r is None:
            continue
        info: dict = next(iter(r.data.get("run_info", {}).values()), {})
        ctrl = "y" if name == "fig4a" else "x"
        if "target" in info:
            rows.append((label, f"{ctrl} = {info['target']:g} m", PAPER))
        rows.append((f"{label[:9]} horizon", f"{r.params.get('duration_s', 2.0):g} s", CHOICE))
    for name in ("fig5a", "fig5b"):
        r = by.get(name)
        if r is not None:
            p = r.params
            rows.append((f"Fig. 5({name[-1]}) trajectory",
                         f"{p.get('controlled')} up at {p.get('speed_m_s'):g} m/s for "
                         f"{p.get('rise_time_s'):g} s and back, then held "
                         f"(duration {p.get('duration_s'):g} s)", CHOICE))
    r = by.get("fig6")
    if r is not None:
        p = r.params
        rows.append(("Fig. 6 trajectory",
                     f"psi locked, phi spun up at {p.get('phi_velocity_rad_s'):g} rad/s, brake "
                     f"released at {p.get('release_time_s'):g} s, then y at "
                     f"{p.get('y_velocity_m_s')} m/s (duration {p.get('duration_s'):g} s)",
                     CHOICE))
    r = by.get("fig4_hardware")
    if r is not None:
        for k, v in r.params.get("hardware_project_choice", {}).items():
            rows.append((f"hardware-like Fig. 4: {k}", f"{v:g}" if isinstance(v, float)
                         else str(v), CHOICE))
    r = by.get("model_error")
    if r is not None:
        p = r.params
        rows.append(("model error: factors, parameters",
                     f"{_fmt_list(p['factors'])}; {', '.join(p['parameters'])}", CHOICE))
    r = by.get("ptp_brake")
    if r is not None:
        for c in r.params.get("cases", []):
            rows.append((f"ptp_brake {c['name']}: start, goal (tip, m)",
                         f"{_fmt_list(c['start'])} branch {c['branch']:+d} to "
                         f"{_fmt_list(c['goal'])}", CHOICE))
        rows.append(("ptp_brake motor limit", f"{r.params.get('torque_limit_Nm'):g} N m",
                     CHOICE))
    r = by.get("switching")
    if r is not None:
        p = r.params
        rows.append(("switching: start (tip, m), y reference velocity",
                     f"{_fmt_list(p['start'])} branch {p['branch']:+d}, "
                     f"{p['velocity']:g} m/s", CHOICE))
    return rows


def _settings(results) -> str:
    rows = settings_rows(results)
    if not rows:
        return ""
    body = "".join(
        f"<tr><td>{html_text(a)}</td><td>{html_text(v)}</td>"
        f"<td class='{'choice' if src == CHOICE else 'paper'}'>{html_text(src)}</td></tr>"
        for a, v, src in rows)
    return ("<h2 id='settings'>Settings: the paper's values and this project's choices</h2>"
            "<table><thead><tr><th>setting</th><th>value</th><th>source</th></tr></thead>"
            f"<tbody>{body}</tbody></table><p class='note'>Rows marked <b>{CHOICE}</b> are "
            "not in the paper: it gives the arm, the start posture and the step targets, not "
            "its gains, horizons or trajectories, so these are this project's.</p>")


def render_report(results, *, meta: dict) -> str:
    """The report as one HTML string (module doc); ``meta`` holds the version, the command,
    the time stamp and whether the run was ``quick``."""
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<title>passivearm: reproduction of Arai &amp; Tachi (1991)</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>Dynamic control of a manipulator with passive joints: reproduction</h1>",
        "<p>H. Arai and S. Tachi, <em>Dynamic Control of a Manipulator with Passive Joints "
        "in an Operational Coordinate Space</em>, Trans. JSME (C), 1991, section 4, "
        "reproduced in simulation on the built-in arm (two links of 0.3 m, m1 = 2.0 kg, "
        "m2 = 1.0 kg, J_M = 0.24 kg m^2, D1 = 2.2 N m s/rad; joint 1 active, joint 2 passive "
        "with a brake). Every run of Figs. 4-7 starts from rest at x = 0.4 m, y = 0 on both "
        "inverse-kinematics branches (psi = +96.38&deg; and -96.38&deg;); the experiments "
        "beyond the paper (ptp_brake, switching) start where their sections say. The "
        "<a href='#settings'>settings table</a> marks every value that is this project's "
        "choice rather than the paper's.</p>",
        f"<p class='meta'>passivearm {html_text(str(meta.get('passivearm_version')))}, "
        f"generated {html_text(str(meta.get('created')))} by "
        f"<code>{html_text(str(meta.get('command')))}</code>"
        + (" (quick mode: coarser maps)" if meta.get("quick") else "") + ".</p>",
        _comparison(results),
        _settings(results),
        "<h2 id='definitions'>Definitions</h2><dl>",
        "".join(f"<dt>{html_text(a)}</dt><dd>{html_text(b)}</dd>" for a, b in DEFINITIONS),
        "</dl>",
    ]
    for r in results:
        title = r.heading
        parts.append(f"<h2 id='{html_text(r.name)}'>{html_text(title)} "
                     f"<small>({html_text(r.name)})</small></h2>")
        for fig_name, paths in r.figures.items():
            png = next((p for p in paths if Path(p).suffix == ".png"), None)
            if png is not None:
                parts.append(f"<figure>{_img(png, fig_name)}<figcaption>"
                             f"{html_text(r.caption)} (files: "
                             + ", ".join(html_text(Path(p).name) for p in paths)
                             + ")</figcaption></figure>")
        if not r.figures:
            parts.append(f"<p>{html_text(r.caption)}</p>")
        parts.append(_motion(r))
        parts.append(_metrics_table(r))
        for note in r.notes:
            parts.append(f"<p class='note'>{html_text(note)}</p>")
        if r.runs:
            parts.append("<p class='meta'>Data: " + ", ".join(
                f"<code>{html_text(r.name)}_{html_text(run)}.csv</code>" for run in r.runs)
                + "</p>")
        elapsed = r.data.get("elapsed_s")
        if elapsed is not None:
            parts.append(f"<p class='meta'>Computed in {elapsed:.2f} s.</p>")
    parts.append("</body></html>\n")
    return "\n".join(parts)


def write_report(results, out_dir, *, meta: dict) -> Path:
    """Write ``report.html`` (:func:`render_report`) into ``out_dir`` atomically."""
    path = Path(out_dir) / "report.html"
    text = render_report(results, meta=meta)
    atomic_write(path, lambda f: f.write(text), mode="w")
    return Path(path)
