"""examples/goto_real_arm.py: a UR5 (wrist 1 failed) and a Panda (joint 4 failed), each braked,
taken from home to two tool poses and back on MuJoCo within the file's limits; every leg
checked from its arrays, the tool on MuJoCo's own frame."""

import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from passivearm.errors import ConfigError  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "goto_real_arm.py"
if not EXAMPLE.is_file():
    pytest.skip("examples/ not next to the package", allow_module_level=True)
try:
    from passivearm.model.robots import robots_dir  # noqa: E402

    robots_dir()
except ConfigError:
    if os.environ.get("CI"):
        raise
    pytest.skip("example-robot-data is not installed: pip install -e '.[test]'",
                allow_module_level=True)

from passivearm.model.robots import robot_path  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402
from passivearm.motion.chain_ik import parse_goal, rotation_log  # noqa: E402


def _example():
    spec = importlib.util.spec_from_file_location("goto_real_arm", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_home_two_poses_and_back(name, tmp_path):
    mod = _example()
    legs = list(mod.legs(name, out=str(tmp_path)))
    assert [label for label, _, _ in legs] == ["pose 1", "pose 2", "home"]
    released = 0
    for label, goal, run in legs:
        res = run.result
        m = run.metrics
        assert m["success"] and res.status.achieved, (label, m)
        file, failed, freeze, tool, home, _ = mod.CASES[name]
        arm = load_urdf(robot_path(file), passive=[failed], brakes=[failed], freeze=freeze)
        lo, hi = arm.joint_limits.T
        assert np.all(res.q >= lo) and np.all(res.q <= hi)
        assert np.all(np.abs(res.tau) <= arm.actuation.torque_limit_array)
        assert res.meta["max_passive_motor_force"] == 0.0
        assert not res.meta["joint_limits_engaged"]
        assert np.abs(res.qd[-1]).max() < 1e-3
        g = parse_goal(arm, goal)
        if g.kind == "joints":
            assert np.abs(res.q[-1] - g.q).max() < 1e-3
        else:
            fm = arm.to_mujoco().frame_motion([tool], res.q[-1], np.zeros(arm.n))[0]
            assert np.linalg.norm(fm.position - g.position) < 1e-3      # the brief's 1 mm
            assert np.linalg.norm(rotation_log(g.rotation @ fm.rotation.T)) < 1e-3
        released += m["brake_cycles"]
        assert (tmp_path / label.replace(" ", "") / "goto_viewer.html").is_file()
    assert released >= 1  # the failed joint was moved through the coupling at least once
