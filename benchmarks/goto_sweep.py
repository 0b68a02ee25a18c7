"""Random goto trials on a public arm with a failed, braked joint, each judged independently.

    python -m benchmarks.goto_sweep ur_description/urdf/ur10_robot.urdf wrist_2_joint tool0 \
        --n 9 --seed 23

Start and goal postures are drawn uniformly over the middle half of every joint's range
(clipped to +-pi); the goals cycle through a frame position, a frame pose and a joint
configuration taken from the goal posture. Each trial is either refused by the planner
(with its one-line reason) or run on MuJoCo and checked from the arrays against MuJoCo's own
frame: tool within 1 mm (orientation 1e-2 rad), every joint inside its range at every
sample, torques within the file's limits, at rest, no motor force on the passive joint, no
MuJoCo limit engaged. A trial whose verdict disagrees with that check, or that is run and
not reached, counts as bad. Prints one line per trial and the tally.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.goto_sweep",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("file", help="path inside example-robot-data's robots/")
    ap.add_argument("joint", help="the failed joint (braked)")
    ap.add_argument("frame", help="the tool frame")
    ap.add_argument("--n", type=int, default=9, help="trials")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--freeze", nargs="*", default=(), metavar="JOINT=VALUE")
    a = ap.parse_args(argv)
    from scipy.spatial.transform import Rotation

    import passivearm as pa
    from passivearm.errors import PassiveArmError
    from passivearm.model.robots import robot_path
    from passivearm.motion.chain_goto import plan_chain_goto
    from passivearm.motion.chain_ik import parse_goal, rotation_log
    from passivearm.motion.chain_run import goto_chain

    warnings.simplefilter("ignore")
    freeze = {k: float(v) for k, _, v in (f.partition("=") for f in a.freeze)} or None
    arm = pa.load_urdf(robot_path(a.file), passive=[a.joint], brakes=[a.joint], freeze=freeze)
    twin = arm.to_mujoco()
    rng = np.random.default_rng(a.seed)
    lo, hi = np.clip(arm.joint_limits.T, -np.pi, np.pi)
    tally = {"reached": 0, "refused": 0, "bad": 0}
    for i in range(a.n):
        q0 = lo + (hi - lo) * rng.uniform(0.25, 0.75, arm.n)
        qg = lo + (hi - lo) * rng.uniform(0.25, 0.75, arm.n)
        fm = arm.frame_motion([a.frame], qg, np.zeros(arm.n))[0]
        xyz = " ".join(f"{v:.4f}" for v in fm.position)
        if i % 3 == 0:
            goal = f"{a.frame} {xyz}"
        elif i % 3 == 1:
            rpy = Rotation.from_matrix(fm.rotation).as_euler("xyz")
            goal = f"{a.frame} {xyz} " + " ".join(f"{v:.5f}" for v in rpy)
        else:
            goal = "joints " + " ".join(f"{v:.4f}" for v in qg)
        c0 = time.process_time()
        try:
            plan = plan_chain_goto(arm, q0, goal)
        except PassiveArmError as exc:
            tally["refused"] += 1
            print(f"[{i}] {goal}: refused ({type(exc).__name__}, planning "
                  f"{time.process_time() - c0:.2f} s CPU): {exc}")
            continue
        c1 = time.process_time()
        run = goto_chain(arm, goal, q0=q0, plan=plan)
        c2 = time.process_time()
        res, m, g = run.result, run.metrics, parse_goal(arm, goal)
        end = twin.frame_motion([a.frame], res.q[-1], np.zeros(arm.n))[0]
        if g.kind == "joints":
            err, rot = float(np.abs(res.q[-1] - g.q).max()), 0.0
        else:
            err = float(np.linalg.norm(end.position - g.position))
            rot = (float(np.linalg.norm(rotation_log(g.rotation @ end.rotation.T)))
                   if g.kind == "pose" else 0.0)
        ok = bool(err < 1e-3 and rot < 1e-2
                  and np.all(res.q >= arm.joint_limits[:, 0])
                  and np.all(res.q <= arm.joint_limits[:, 1])
                  and np.all(np.abs(res.tau) <= arm.actuation.torque_limit_array * (1 + 1e-12))
                  and np.abs(res.qd[-1]).max() < 1e-3
                  and res.meta["max_passive_motor_force"] == 0.0
                  and not res.meta["joint_limits_engaged"])
        good = ok and m["success"]
        tally["reached" if good else "bad"] += 1
        print(f"[{i}] {goal}: {'reached' if good else 'BAD'} ({[s.kind for s in plan.segments]}"
              f", error {err:.1e}, {m['brake_cycles']} release(s), planning {c1 - c0:.2f} s "
              f"CPU, run {m['duration'] / (c2 - c1):.1f} x real time CPU)")
    print(tally)
    return 0 if tally["bad"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
