"""ExperimentResult's save vocabulary: to_npz / from_npz keep every run bit for bit and the
data (maps, stick frames, events, NaN, paths) as they were; to_csv is the metrics table with
units."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from passivearm import ConfigError, CouplingController, Step, paper_arm, simulate
from passivearm.experiments.paper import singularity_map
from passivearm.experiments.registry import ExperimentResult


@pytest.fixture(scope="module")
def result():
    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    runs = {}
    for c in ("y", "x"):
        ctrl = CouplingController(arm, [c], reference=Step([0.05 if c == "y" else 0.42]))
        runs[f"{c}_step"] = simulate(arm, ctrl, q0=q0, duration=0.3)
    xs = np.linspace(-0.5, 0.5, 9)
    smap = singularity_map(arm, "y", xs, xs, branch=1)
    smap.update(controlled="y", branch=1)
    res = ExperimentResult(
        name="demo", caption="two steps", kind="step", runs=runs,
        metrics={"y_step": {"final_error": float(abs(runs["y_step"].coord("y")[-1] - 0.05)),
                            "peak_torque": float(np.abs(runs["y_step"].tau).max()),
                            "stopped_at": math.nan, "verdict": "ok, settled"},
                 "x_step": {"final_error": 1e-3}},
        params={"duration": 0.3, "branches": (1, -1)},
        data={"maps": [smap], "sticks": {"y_step": (runs["y_step"].t[::100],
                                                    np.ones((3, 3, 2)))},
              "events": [(0.1, "y controlled")], "start": (0.4, 0.0),
              "animation": {"run": "y_step", "path": Path("demo_animation.gif")},
              "by_branch": {1: "psi_pos", -1: "psi_neg"}},
        paper={"y_step": {"final_error": 0.0}}, notes=["a note"],
        figures={"fig": [Path("fig.png")]})
    return res


def test_npz_round_trip_keeps_runs_and_data(result, tmp_path):
    path = result.to_npz(tmp_path / "demo.npz")
    assert path == tmp_path / "demo.npz"
    back = ExperimentResult.from_npz(path)
    assert (back.name, back.caption, back.kind) == ("demo", "two steps", "step")
    assert list(back.runs) == list(result.runs)
    for name, run in result.runs.items():
        got = back.runs[name]
        for f in ("t", "q", "qd", "tau", "measure", "p", "ref", "locked"):
            np.testing.assert_array_equal(getattr(got, f), getattr(run, f))
        assert got.controlled == run.controlled and got.arm_spec == run.arm_spec
    # the physics read back: the y step's final tip height is the saved final error's source
    y = back.runs["y_step"].coord("y")[-1]
    assert abs(y - 0.05) == back.metrics["y_step"]["final_error"]
    m, m0 = back.data["maps"][0], result.data["maps"][0]
    np.testing.assert_array_equal(m["measure"], m0["measure"])  # NaN outside the reach too
    assert np.isnan(m["measure"]).any() and m["controlled"] == "y"
    t, frames = back.data["sticks"]["y_step"]
    np.testing.assert_array_equal(t, result.data["sticks"]["y_step"][0])
    assert frames.shape == (3, 3, 2)
    assert back.data["events"] == [(0.1, "y controlled")] and back.data["start"] == (0.4, 0.0)
    assert back.data["animation"]["path"] == Path("demo_animation.gif")
    assert back.data["by_branch"] == {1: "psi_pos", -1: "psi_neg"}
    assert math.isnan(back.metrics["y_step"]["stopped_at"])
    assert back.params == {"duration": 0.3, "branches": (1, -1)}
    assert back.paper == result.paper and back.notes == ["a note"]
    assert back.figures == {"fig": [Path("fig.png")]}


def test_csv_is_the_metrics_table_with_units(result, tmp_path):
    path = result.to_csv(tmp_path / "demo.csv")
    rows = list(csv.DictReader(path.open()))
    assert [(r["run"], r["metric"]) for r in rows] == [
        ("y_step", "final_error"), ("y_step", "peak_torque"), ("y_step", "stopped_at"),
        ("y_step", "verdict"), ("x_step", "final_error")]
    by = {(r["run"], r["metric"]): r for r in rows}
    assert float(by["y_step", "peak_torque"]["value"]) == result.metrics["y_step"][
        "peak_torque"]
    assert by["y_step", "peak_torque"]["unit"] == "N m"
    assert by["y_step", "final_error"]["unit"] == "m" and by["y_step", "final_error"][
        "paper"] == "0.0"
    assert by["y_step", "verdict"]["value"] == "ok, settled"  # quoted, comma kept
    assert by["x_step", "final_error"]["paper"] == ""


def test_unsaveable_data_and_foreign_files_are_refused(result, tmp_path):
    bad = ExperimentResult(name="bad", caption="", kind="step", data={"x": object()})
    with pytest.raises(ConfigError, match=r"cannot save experiment\['data'\]\['x'\]"):
        bad.to_npz(tmp_path / "bad.npz")
    assert not (tmp_path / "bad.npz").exists()
    result.runs["y_step"].to_npz(tmp_path / "run.npz")
    with pytest.raises(ConfigError, match="not a passivearm experiment file"):
        ExperimentResult.from_npz(tmp_path / "run.npz")
    (tmp_path / "trunc.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ConfigError, match="not a complete passivearm experiment file"):
        ExperimentResult.from_npz(tmp_path / "trunc.npz")
