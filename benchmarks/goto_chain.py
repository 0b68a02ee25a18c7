"""goto on model-file arms (passivearm.motion.chain_goto): planning time of a 6- and a 7-joint
goto (targets: <= 2 s on one core for 7 joints) and the executed run's speed on MuJoCo
(target: >= 5 x real time). Times are CPU seconds of this process (time.process_time, one
core; the machine may be shared) and wall seconds; the legs are examples/goto_real_arm.py's:
home -> two tool poses -> home, failed joint braked."""

from __future__ import annotations

import time

import numpy as np

#: (name, file, failed joint, frozen joints, home rad, goals)
CASES = (
    ("UR5, wrist 1 failed", "ur_description/urdf/ur5_robot.urdf", "wrist_1_joint", None,
     [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
     ["tool0 0.4 0.25 0.35 3.14159 0 0", "tool0 0.45 -0.2 0.3 3.14159 0.3 0"]),
    ("Panda, joint 4 failed", "panda_description/urdf/panda.urdf", "panda_joint4",
     {"panda_finger_joint1": 0.0}, [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
     ["panda_hand_tcp 0.45 0.2 0.35 3.14159 0 0", "panda_hand_tcp 0.4 -0.25 0.45 3.0 0.3 0.5"]),
)


def bench_goto(tab, quick: bool, res: dict) -> None:
    """Plan and run each case's legs; rows per arm: the worst planning time, the slowest
    executed run (simulated s per CPU s and per wall s), all legs reached."""
    import passivearm as pa
    from passivearm.model.robots import robot_path
    from passivearm.motion.chain_goto import plan_chain_goto
    from passivearm.motion.chain_run import goto_chain

    print("goto on URDF arms (MuJoCo): planning time and executed speed")
    out = {}
    for name, file, failed, freeze, home, poses in CASES:
        arm = pa.load_urdf(robot_path(file), passive=[failed], brakes=[failed], freeze=freeze)
        goals = poses + ["joints " + " ".join(map(str, home))]
        q = np.array(home)
        goto_chain(arm, goals[0], q0=q)  # warm-up: kernels loaded, MuJoCo model built
        legs = []
        for g in goals:
            c0, w0 = time.process_time(), time.perf_counter()
            plan = plan_chain_goto(arm, q, g)
            c1, w1 = time.process_time(), time.perf_counter()
            run = goto_chain(arm, g, q0=q, plan=plan)
            c2, w2 = time.process_time(), time.perf_counter()
            sim = float(run.result.t[-1])
            legs.append({"goal": g, "plan_cpu_s": c1 - c0, "plan_wall_s": w1 - w0,
                         "run_cpu_s": c2 - c1, "run_wall_s": w2 - w1, "simulated_s": sim,
                         "phases": [s.kind for s in plan.segments],
                         "success": bool(run.metrics["success"])})
            q = run.result.q[-1].copy()
        out[name] = legs
        plan_cpu = max(v["plan_cpu_s"] for v in legs)
        speed_cpu = min(v["simulated_s"] / v["run_cpu_s"] for v in legs)
        speed_wall = min(v["simulated_s"] / v["run_wall_s"] for v in legs)
        tab.add("goto", f"{name}: slowest planning (CPU)", plan_cpu, "s",
                target="<= 2 s" if arm.n == 7 else None,
                met=plan_cpu <= 2.0 if arm.n == 7 else None)
        tab.add("goto", f"{name}: slowest executed run (CPU)", speed_cpu, "x real time",
                target=">= 5", met=speed_cpu >= 5.0)
        tab.add("goto", f"{name}: slowest executed run (wall)", speed_wall, "x real time")
        tab.add("goto", f"{name}: legs reached", sum(v["success"] for v in legs), "of "
                f"{len(legs)}", met=all(v["success"] for v in legs))
    res["goto"] = out
