"""A real arm with a failed motor, as shipped, on MuJoCo: ask what to control, then do it.

    python3 -m pip install -e '.[models,robots]'
    python3 examples/failed_motor.py ur5        # 6 joints, wrist 1 failed
    python3 examples/failed_motor.py panda      # 7 joints (fingers frozen), joint 5 failed
    python3 examples/failed_motor.py xarm7      # 7 joints, joint 2 (shoulder) failed

Both arms come from the PyPI package ``example-robot-data`` (URDF, file's effort limits on
by default). The script prints the advice (passivearm.analysis.advise: its best sets
verified by 10 s closed-loop runs on MuJoCo with the file's torque limits and joint ranges),
takes the best verified set that holds the end effector's position, steps the tool 2 cm in x
on MuJoCo within the file's torque limits, and prints the run's status (exit 1 when no
verified set holds the tool or the step is not achieved). docs/failed-motor.md walks through
the output.
"""

from __future__ import annotations

import sys

import numpy as np

import passivearm as pa
from passivearm.analysis.advise import advise
from passivearm.control import CouplingController, Step
from passivearm.model.robots import robot_path
from passivearm.sim.mujoco_engine import simulate_mujoco

CASES = {
    # file, failed joint, end effector, posture (rad), frozen joints
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "wrist_1_joint", "tool0",
            [0.3, -1.0, 1.8, -0.3, -1.57, 0.0], None),
    "panda": ("panda_description/urdf/panda.urdf", "panda_joint5", "panda_hand_tcp",
              [0.147, 0.613, 1.609, -2.303, -1.281, 2.124, 0.586], {"panda_finger_joint1": 0.0}),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "joint2", "link_eef",
              [1.696, 0.22, -1.489, 0.717, 1.797, 0.825, -1.342], None),
}


def missing_extras() -> list[str]:
    """The extras this script needs that are not installed: 'models' (Pinocchio, MuJoCo),
    'robots' (example-robot-data); all named at once, not one per attempt."""
    from passivearm._optional import require
    from passivearm.errors import PassiveArmError
    from passivearm.model.robots import robots_dir

    missing = []
    try:
        for module in ("pinocchio", "mujoco"):
            require(module)
    except PassiveArmError:
        missing.append("models")
    try:
        robots_dir()
    except PassiveArmError:
        missing.append("robots")
    return missing


def main(name: str = "ur5") -> int:
    missing = missing_extras()
    if missing:
        print(f"examples/failed_motor.py needs the 'models,robots' extras ({', '.join(missing)} "
              "missing here): python3 -m pip install -e '.[models,robots]'", file=sys.stderr)
        return 2
    if name not in CASES:
        print(f"examples/failed_motor.py: unknown arm {name!r}; choose one of "
              f"{', '.join(CASES)}", file=sys.stderr)
        return 2
    file, failed, ee, q0, freeze = CASES[name]
    arm = pa.load_urdf(robot_path(file), passive=[failed], freeze=freeze)
    q0 = np.array(q0)
    print(f"{file}: joints {list(arm.joint_names)}, failed {failed}, motor limits "
          f"{list(arm.actuation.torque_limit)} N m (from the file)")
    adv = advise(arm, q0=q0, frame=ee)
    print(adv.table(8))
    print(adv.why)
    # the best verified set that holds the end effector's position (x, y, z): its pose
    # (position and orientation) where such a set held, ranked first
    best = next((c for c in adv.candidates
                 if c.task and c.verified is not None and c.verified.achieved), None)
    if best is None:
        print("no verified set holds the tool's position at this posture")
        return 1
    print(f"controlling {list(best.controlled)}: {best.reason}; verified: "
          f"{best.verified.message}")
    # orientation components (a pose set) continuous about q0
    cs = arm.coordinates(list(best.controlled), about=q0)
    y0 = cs.value(q0)
    target = y0 + np.r_[0.02, np.zeros(len(y0) - 1)]
    ctrl = CouplingController(arm, cs, reference=Step(target))
    res = simulate_mujoco(arm, ctrl, q0=q0, duration=3.0, substeps=4)
    print(res.status.summary())
    print(f"tool moved {1e3 * (res.p[-1, 0] - res.p[0, 0]):.3f} mm in x; peak |tau| / limit "
          f"{np.max(np.abs(res.tau) / arm.actuation.torque_limit_array):.2f}; the failed joint "
          f"swung {np.ptp(res.q[:, arm.joint_index(failed)]):.3f} rad")
    return 0 if res.status.achieved else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
