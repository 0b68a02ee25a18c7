"""``passivearm reproduce``: every promised file, progress lines, atomic outputs, and the
registry through which other modules add experiments."""

import json
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from passivearm.cli import main
from passivearm.cli.reproduce import reproduce
from passivearm.errors import ConfigError
from passivearm.experiments import EXPERIMENTS, ExperimentResult, register_experiment
from passivearm.sim import SimResult


def png_size(path):
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def quick_run(quick_reproduction):
    """``passivearm reproduce --out DIR --quick`` through the CLI entry point (run once per
    session, tests/conftest.py)."""
    out, lines = quick_reproduction
    summary = json.loads((out / "summary.json").read_text(),
                         parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    return out, summary, lines


def test_quick_run_writes_every_promised_file(quick_run):
    out, summary, lines = quick_run
    exps = summary["experiments"]
    assert list(exps) == list(EXPERIMENTS)
    for name, e in exps.items():
        assert e["runs"] or name == "fig7"
        for csv in e["runs"]:
            assert (out / csv).stat().st_size > 1000
        assert e["figures"], f"{name} produced no figure"
        for fig_name, files in e["figures"].items():
            assert sorted(files) == [f"{fig_name}.png", f"{fig_name}.svg"]
            w, h = png_size(out / f"{fig_name}.png")
            assert w > 300 and h > 200
            root = ET.parse(out / f"{fig_name}.svg").getroot()
            assert root.tag.endswith("svg")
    for m in ("y_psi_pos", "y_psi_neg", "x_psi_pos", "x_psi_neg"):
        assert (out / f"fig7_{m}.csv").exists()
    assert (out / "fig7_maps.npz").exists()
    assert (out / "report.html").stat().st_size > 10000
    assert not list(out.glob("*.part"))
    # the only hidden files: the output set's manifest (written last) and its lock
    assert {p.name for p in out.glob(".*")} == {".passivearm-manifest.json", ".passivearm.lock"}
    # one progress line per experiment, with its timing, then the summary line; the CLI
    # runs the experiments in worker processes (--jobs), so lines come as they finish
    assert len(lines) == len(exps) + 1
    named = sorted(line.split()[1] for line in lines[:-1])
    assert named == sorted(exps)
    for k, line in enumerate(lines[:-1], 1):
        assert line.startswith(f"[{k}/{len(exps)}] ") and " s run" in line
    assert "report.html" in lines[-1]


def test_summary_is_strict_json_with_the_metrics(quick_run):
    _, summary, _ = quick_run
    assert summary["quick"] is True
    exps = summary["experiments"]
    a = exps["fig4a"]
    assert a["paper"]["psi_pos"]["steady_state_error"] == pytest.approx(0.14e-3)
    assert exps["fig4b"]["paper"]["psi_neg"]["steady_state_error"] == pytest.approx(0.08e-3)
    assert a["metrics"]["psi_pos"]["final_error"] < 1e-6
    assert a["metrics"]["psi_pos"]["stopped_at"] is None
    assert summary["units"]["settling_time"] == "s"
    assert "fig4a_psi_pos.csv" in a["runs"]


def test_csv_holds_the_run(quick_run):
    out, _, _ = quick_run
    sim = EXPERIMENTS["fig5a"](quick=True).runs["psi_neg"]      # deterministic: same run
    back = SimResult.load(out / "fig5a_psi_neg.csv")
    np.testing.assert_allclose(back.t, sim.t)
    np.testing.assert_allclose(back.coord("y"), sim.coord("y"), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(back.ref, sim.ref, rtol=1e-9, atol=1e-12)


def test_report_puts_the_paper_beside_the_simulation(quick_run):
    out, summary, _ = quick_run
    text = (out / "report.html").read_text()
    assert "<img" in text and 'src="http' not in text and "<script" not in text
    n_figs = sum(len(e["figures"]) for e in summary["experiments"].values())
    assert text.count('src="data:image/png;base64,') == n_figs
    i = text.index("The paper beside the simulation")
    table = text[i:text.index("</table>", i)]
    assert "<td>0.14</td>" in table and "<td>0.08</td>" in table
    ideal = summary["experiments"]["fig4a"]["metrics"]["psi_pos"]["steady_state_error"] * 1e3
    assert f"<td>{ideal:.3g}</td>" in table
    assert "ideal" in text and "hardware-like" in text and "2 % band" in text


def test_interrupted_run_leaves_no_report(tmp_path, monkeypatch):
    """Output sets (issue 9, defect 8): an interrupted run writes nothing into the directory;
    the previous set stays exactly as it was, no file of the new run and no staging left."""
    from passivearm.outdir import OutputSet

    with OutputSet(tmp_path) as previous:  # a previous run's set, with its manifest
        (previous.stage / "report.html").write_text("<html>the previous run</html>")
        (previous.stage / "summary.json").write_text("{}")
        previous.commit(summary="report.html")
    calls = []

    def boom(*, quick=False):
        calls.append(1)
        raise KeyboardInterrupt

    monkeypatch.setitem(EXPERIMENTS, "fig5a", boom)
    with pytest.raises(KeyboardInterrupt):
        reproduce(tmp_path, quick=True, only=["fig4b", "fig5a", "fig6"],
                  progress=lambda s: None)
    assert calls
    assert (tmp_path / "report.html").read_text() == "<html>the previous run</html>"
    assert (tmp_path / "summary.json").read_text() == "{}"
    assert not (tmp_path / "fig4b.png").exists()  # fig4b finished, but in the aborted set
    assert not (tmp_path / "fig6.png").exists()
    assert not list(tmp_path.glob(".*.part"))
    assert not list(tmp_path.glob(".passivearm-stage-*"))


def test_cli_reproduce_only_and_list(tmp_path, capsys):
    assert main(["reproduce", "--list"]) == 0
    listed = capsys.readouterr().out
    for name in EXPERIMENTS:
        assert name in listed
    assert main(["reproduce", "--out", str(tmp_path), "--quick", "--only", "fig4b"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 2 and out[0].startswith("[1/1] fig4b")
    assert (tmp_path / "report.html").exists() and (tmp_path / "fig4b_psi_pos.csv").exists()
    assert main(["reproduce", "--out", str(tmp_path), "--only", "nope"]) == 2
    assert "unknown experiment 'nope'" in capsys.readouterr().err


def test_out_must_be_a_directory(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ConfigError, match="not a directory"):
        reproduce(f, only=["fig4b"], progress=lambda s: None)


def test_another_module_can_register_an_experiment(tmp_path):
    from passivearm import CouplingController, Step, paper_arm, simulate

    @register_experiment("extra_demo", order=99)
    def extra_demo(*, quick: bool = False) -> ExperimentResult:
        """A registered extension (like the motion layer's brake PTP example)."""
        arm = paper_arm()
        q0 = arm.inverse_kinematics(0.4, 0.0)
        sim = simulate(arm, CouplingController(arm, ["y"], reference=Step([0.02])), q0=q0,
                       duration=0.5)
        return ExperimentResult(name="extra_demo", caption="Extension: a short step",
                                kind="timeseries", runs={"demo": sim},
                                metrics={"demo": {"peak_torque": float(abs(sim.tau).max())}})

    try:
        assert list(EXPERIMENTS)[-1] == "extra_demo"
        with pytest.raises(ConfigError, match="registered twice"):
            register_experiment("extra_demo")(lambda **k: None)
        info = reproduce(tmp_path, quick=True, only=["extra_demo"], progress=lambda s: None)
        assert (tmp_path / "extra_demo_demo.csv").exists()
        png_size(tmp_path / "extra_demo.png")
        assert "Extension: a short step" in (tmp_path / "report.html").read_text()
        assert info["results"][0].metrics["demo"]["peak_torque"] > 1.0
    finally:
        EXPERIMENTS.pop("extra_demo", None)


def test_report_states_the_gains_and_marks_this_projects_choices(quick_run):
    out, summary, _ = quick_run
    text = (out / "report.html").read_text()
    i = text.index("<h2 id='settings'>")
    table = text[i:text.index("</table>", i)]
    rows = {}
    for row in table.split("<tr>")[2:]:
        cells = [c.split("</td>")[0] for c in row.split("<td")[1:]]
        rows[cells[0].lstrip(">")] = (cells[1].lstrip(">"), cells[2].split(">", 1)[1])
    gains = rows["PID gains of eq (9) (every pole of eq (10) at -10 rad/s)"]
    assert "K_p = 300 1/s^2, K_v = 30 1/s, K_i = 1000 1/s^3" in gains[0]
    choice, paper = "this project&#x27;s choice", "the paper"
    assert gains[1] == choice
    assert rows["start posture of Figs. 4-7 (tip x, y), at rest"] == ("(0.4, 0) m", paper)
    assert rows["Fig. 4(a) step target"] == ("y = 0.05 m", paper)
    assert rows["Fig. 4(a) horizon"] == ("2 s", choice)
    for name in ("Fig. 5(a) trajectory", "Fig. 5(b) trajectory", "Fig. 6 trajectory"):
        assert rows[name][1] == choice, name
    extra = [k for k in rows if k.startswith(("ptp_brake", "switching"))]
    assert extra and all(rows[k][1] == choice for k in extra)
    # the header no longer claims that every run starts from (0.4, 0)
    assert "Every run of Figs. 4-7 starts from rest at x = 0.4 m" in text
    # ... because an extra experiment starts elsewhere, and its row says where
    start = summary["experiments"]["switching"]["params"]["start"]
    assert tuple(start) != (0.4, 0.0)
    assert rows["switching: start (tip, m), y reference velocity"][0].startswith(
        f"({start[0]:g}, {start[1]:g})")


def test_worker_processes_write_the_same_outputs_in_registry_order(tmp_path):
    """jobs=2: the experiments run in two spawned workers; summary and report list them in
    the registry's order and each run's numbers equal an in-process run."""
    from passivearm.experiments import get_experiment

    lines = []
    info = reproduce(tmp_path, quick=True, only=["fig6", "fig4b"], jobs=2,
                     progress=lines.append)
    assert [r.name for r in info["results"]] == ["fig6", "fig4b"]
    assert sorted(ln.split()[1] for ln in lines[:2]) == ["fig4b", "fig6"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert list(summary["experiments"]) == ["fig6", "fig4b"]
    local = get_experiment("fig4b")(quick=True)
    for run, sim in local.runs.items():
        theirs = SimResult.load(tmp_path / f"fig4b_{run}.csv")
        np.testing.assert_allclose(theirs.q, sim.q, rtol=1e-9, atol=0)  # CSV: 10 digits
        assert summary["experiments"]["fig4b"]["metrics"][run]["steady_state_error"] == \
            pytest.approx(local.metrics[run]["steady_state_error"], rel=1e-12)
    assert (tmp_path / "fig6.png").exists() and (tmp_path / "report.html").exists()
    with pytest.raises(ConfigError, match="jobs"):
        reproduce(tmp_path / "bad", only=["fig4b"], jobs=0)
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--jobs", "zero", "--only", "fig4b"])
    assert exc.value.code == 2


def test_every_metric_has_its_unit_and_the_report_says_what_it_shows(quick_run):
    """Every metric of a fresh run has a unit in summary.json's units and a row label with
    its displayed unit in the report (no metre value in a bare or mm-labelled cell); the
    report has no note about viewers or animations left out, and no heading cut open."""
    import re

    from passivearm.report.html import DISPLAY

    out, summary, _ = quick_run
    units = summary["units"]
    for name, e in summary["experiments"].items():
        for run, metrics in e["metrics"].items():
            for key in metrics:
                assert key in units, f"{name} {run}: {key} has no unit in summary.json"
                assert key in DISPLAY, f"{name} {run}: {key} has no report label"
                label, unit, scale = DISPLAY[key]
                if units[key] == "m":
                    assert (unit, scale) in (("mm", 1e3), ("m", 1.0)), key
    page = (out / "report.html").read_text()
    assert "No viewer" not in page and "No animation" not in page
    for head in re.findall(r"<h2[^>]*>(.*?)<small>", page):
        assert head.count("(") == head.count(")"), head
