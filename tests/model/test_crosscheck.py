"""The cross-validation of the paper's arm: closed form vs Pinocchio vs MuJoCo, models to
1e-10 and closed-loop step responses to 1e-6 m over 3 s, and that the check can fail."""

import json

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from passivearm.data.models import path  # noqa: E402
from passivearm.model.mjcf import load_mjcf  # noqa: E402
from passivearm.validation import crosscheck  # noqa: E402


def test_run_crosscheck_passes_and_writes_its_report(tmp_path):
    report = crosscheck.run_crosscheck(tmp_path, states=30)
    assert report["passed"]
    for pair in ("planar-urdf", "planar-mjcf", "urdf-mjcf"):
        assert max(report["models"][pair].values()) <= 1e-10
    steps = report["step_responses"]
    assert set(steps) == {"fig4a_up", "fig4a_down", "fig4b_up", "fig4b_down"}
    for case in steps.values():
        assert case["samples"] == 3001  # 3 s at 1 ms
        assert case["max_tip_distance_m"] <= 1e-6
    # the runs reach the paper's targets (not a trivial agreement of two arms at rest)
    assert abs(steps["fig4a_up"]["final_builtin_m"] - 0.05) < 1e-6
    assert abs(steps["fig4b_up"]["final_builtin_m"] - 0.45) < 1e-6
    on_disk = json.loads((tmp_path / "crosscheck.json").read_text())
    assert on_disk["passed"] and on_disk["models"] == report["models"]


def test_model_comparison_detects_a_wrong_rotor_inertia():
    arms = crosscheck._arms()
    arms["mjcf"] = load_mjcf(path("arai_tachi.xml"), armature={"phi": 0.2400001})
    pairs = crosscheck.compare_models(arms, states=5)
    assert pairs["planar-mjcf"]["M"] == pytest.approx(1e-7, rel=1e-3)
    assert pairs["planar-urdf"]["M"] <= 1e-12


def test_step_comparison_detects_a_different_plant():
    arms = crosscheck._arms()
    arms["mjcf"] = load_mjcf(path("arai_tachi.xml"), damping={"phi": 2.21})
    out = crosscheck.compare_step_responses(arms, duration=0.5)
    assert max(c["max_tip_distance_m"] for c in out.values()) > 1e-6


def test_finite_difference_check_detects_a_wrong_jacobian():
    arm = crosscheck._arms()["urdf"]

    class Broken:
        def __init__(self, cs):
            self.cs = cs

        def evaluate(self, q, qd):
            p, J, a = self.cs.evaluate(q, qd)
            return p, J * 1.001, a

        def value(self, q):
            return self.cs.value(q)

        def jacobian(self, q):
            return self.evaluate(q, np.zeros_like(q))[1]

    class BrokenArm:
        n = arm.n

        def coordinates(self, names):
            return Broken(arm.coordinates(names))

    err = crosscheck.finite_difference_errors(BrokenArm(), ["tip.x", "tip.y"], states=3)
    assert err["J"] > 1e-4


def test_command_line_entry_point(tmp_path, capsys):
    status = crosscheck.main(["--states", "5", "--out", str(tmp_path / "cc.json")])
    assert status == 0
    text = capsys.readouterr().out
    assert "PASSED" in text and "planar-mjcf" in text
    assert (tmp_path / "cc.json").exists()


def test_check_model_passes_for_independent_files_and_the_cli_runs(tmp_path, capsys):
    from test_independent_arms import LIFT_ARM, URDF_SPATIAL

    (tmp_path / "lift.xml").write_text(LIFT_ARM)
    (tmp_path / "crane.urdf").write_text(URDF_SPATIAL)
    mj = crosscheck.check_model(tmp_path / "lift.xml", states=10)
    assert mj["passed"] and mj["passive"] == ["tilt"]
    assert max(mj["models"]["mujoco"].values()) <= 1e-10
    # an independent parse of the same MJCF (Pinocchio's reader) where it can read the file:
    # LIFT_ARM's tool takes its inertia from a geom, which it cannot
    assert "pinocchio_mjcf" not in mj["models"] and "geoms" in mj["notes"][0]
    explicit = LIFT_ARM.replace(
        '<geom type="box" size="0.05 0.02 0.01" density="5000" pos="0.05 0 0"/>',
        '<inertial pos="0.05 0 0" mass="0.2" diaginertia="1e-4 2e-4 2e-4"/>')
    (tmp_path / "lift2.xml").write_text(explicit)
    two = crosscheck.check_model(tmp_path / "lift2.xml", states=10)
    assert two["passed"] and max(two["models"]["pinocchio_mjcf"].values()) <= 1e-10
    status = crosscheck.main(["--model", str(tmp_path / "crane.urdf"), "--passive", "wrist",
                              "--states", "10", "--out", str(tmp_path / "cc.json")])
    assert status == 0
    out = capsys.readouterr().out
    assert "crane.urdf" in out and "PASSED" in out
    assert json.loads((tmp_path / "cc.json").read_text())["passive"] == ["wrist"]


def test_compare_with_mujoco_detects_a_wrong_model():
    from test_independent_arms import LIFT_ARM, urdf_spatial

    for arm in (load_mjcf(LIFT_ARM), urdf_spatial()):
        good = arm.mass_and_bias

        def wrong(q, qd, good=good):
            M, b = good(q, qd)
            return M * (1 + 1e-6), b

        arm.mass_and_bias = wrong
        assert max(crosscheck.compare_with_mujoco(arm, states=5).values()) > 1e-9
