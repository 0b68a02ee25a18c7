"""A real arm with a failed, braked joint taken from home to two tool poses and back, on MuJoCo.

    python3 -m pip install -e '.[models,robots]'
    python3 examples/goto_real_arm.py ur5          # 6 joints, wrist 1 failed (braked)
    python3 examples/goto_real_arm.py panda        # 7 joints (fingers frozen), joint 4 failed
    python3 examples/goto_real_arm.py ur5 runs/ur5 # also write each leg's CSV, NPZ, viewer

Both arms come from the PyPI package ``example-robot-data`` (URDF, the file's effort limits
and joint ranges). Each leg is one :func:`passivearm.motion.goto` (docs/motion.md, "Arms
from model files"): planned and checked before the arm moves, run on MuJoCo, judged from the
recorded arrays. A pose the r = n - 1 motors cannot reach with the failed joint where it is
needs a brake release: a coupling phase moves the failed joint through the others' motion.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import passivearm as pa
from passivearm.model.robots import robot_path
from passivearm.motion import goto

CASES = {
    # file, failed joint, frozen joints, tool frame, home (rad), two tool poses
    # (x y z m, roll pitch yaw rad)
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "wrist_1_joint", None, "tool0",
            [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
            [(0.40, 0.25, 0.35, np.pi, 0.0, 0.0), (0.45, -0.20, 0.30, np.pi, 0.3, 0.0)]),
    "panda": ("panda_description/urdf/panda.urdf", "panda_joint4",
              {"panda_finger_joint1": 0.0}, "panda_hand_tcp",
              [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
              [(0.45, 0.20, 0.35, np.pi, 0.0, 0.0), (0.40, -0.25, 0.45, 3.0, 0.3, 0.5)]),
}


def legs(name: str = "ur5", out: str | None = None):
    """Run home -> pose 1 -> pose 2 -> home; yields (label, goal, run)."""
    file, failed, freeze, tool, home, poses = CASES[name]
    arm = pa.load_urdf(robot_path(file), passive=[failed], brakes=[failed], freeze=freeze)
    q = np.array(home)
    goals = [(f"pose {i + 1}", f"{tool} " + " ".join(f"{v:.6g}" for v in p))
             for i, p in enumerate(poses)]
    goals.append(("home", "joints " + " ".join(f"{v:.6g}" for v in home)))
    for label, goal in goals:
        run = goto(arm, goal, q0=q)
        if out is not None:
            d = Path(out) / label.replace(" ", "")
            d.mkdir(parents=True, exist_ok=True)
            run.to_npz(d / "goto.npz")
            run.to_csv(d / "goto.csv")
            from passivearm.viewer.html import write_viewer

            write_viewer(run.result, d / "goto_viewer.html", arm=arm, title=f"{name} {label}")
        yield label, goal, run
        q = run.result.q[-1].copy()


def main(name: str = "ur5", out: str | None = None) -> int:
    file, failed, *_ = CASES[name]
    print(f"{file}: {failed} failed and braked; motors' limits from the file")
    ok = True
    for label, goal, run in legs(name, out):
        m = run.metrics
        phases = " ".join(s.kind for s in run.plan.segments)
        unit, scale = ("rad", 1.0) if goal.startswith("joints") else ("mm", 1e3)
        print(f"{label:7s} {goal}\n        plan [{phases}] in {m['planning_time']:.2f} s; "
              f"{run.result.status.message}; error {m['tool_error'] * scale:.4f} {unit}, "
              f"time to goal {m['time_to_goal']:.2f} s, brake releases {m['brake_cycles']}, "
              f"peak torque {100 * m['peak_torque_ratio']:.0f} % of the limit")
        ok = ok and m["success"]
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
