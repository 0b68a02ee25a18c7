"""Minimum-time brake point-to-point on the paper's arm (30 N m): on seeded start/goal pairs
(:func:`passivearm.motion.optimal_goto.benchmark_pairs`, goals on both sides of the singular
band), the heuristic planner's executed time to goal over the optimum T* (the shortest
optimised duration found, :func:`~passivearm.motion.optimal_goto.optimal_plan`), and the time
to goal of ``goto(planner="optimal")`` executed in closed loop over T* (target of issue 27:
<= 1.3 at the median). Each optimum is also replayed on MuJoCo (the shipped MJCF, the same
tracker): goal within 0.1 mm at rest, no force on the passive joint, torque within 30 N m,
status achieved. Times are simulated seconds, not CPU time."""

from __future__ import annotations

import numpy as np


def bench_brakeopt(tab, quick: bool, res: dict) -> None:
    from passivearm.data.models import path
    from passivearm.model.mjcf import load_mjcf
    from passivearm.model.planar import paper_arm
    from passivearm.motion.optimal_goto import benchmark_pairs
    from passivearm.motion.run import goto
    from passivearm.optimal import ModeTracker, ModeTrajectory
    from passivearm.sim.mujoco_engine import simulate_mujoco

    print("minimum-time brake point-to-point (paper's arm, 30 N m): heuristic and optimal goto")
    arm = paper_arm(torque_limit=30.0)
    plant = load_mjcf(path("arai_tachi.xml"), passive=["psi"], brakes=["psi"],
                      torque_limit=[30.0])
    rows = []
    for q0, goal in benchmark_pairs(arm, 6 if quick else 14, seed=0):
        run = goto(arm, goal, q0=q0, planner="optimal", margin=0.5)
        m = run.metrics
        # the same optimum replayed on MuJoCo (the shipped MJCF), judged from its arrays
        traj = ModeTrajectory.from_dict(run.result.meta["optimal"]["trajectory"])
        mj = simulate_mujoco(plant, ModeTracker(arm, traj, tip=goal), q0=q0,
                             duration=traj.duration + 0.6, locked=[False, True])
        mj_err = float(np.hypot(*(arm.tip(mj.q[-1]) - goal)))
        mj_ok = bool(mj_err <= 1e-4 and np.abs(mj.qd[-1]).max() <= 1e-3
                     and np.abs(mj.tau).max() <= 30.0 and mj.status.achieved
                     and mj.meta["max_passive_motor_force"] == 0.0)
        rows.append({"q0": q0.tolist(), "goal": list(goal), "optimum_s": m["optimal_duration"],
                     "heuristic_s": m["heuristic_time_to_goal"],
                     "optimal_goto_s": m["time_to_goal"], "success": bool(m["success"]),
                     "achieved": bool(run.result.status.achieved),
                     "mujoco_tip_error_m": mj_err, "mujoco_ok": mj_ok})
        print(f"    goal ({goal[0]:+.3f}, {goal[1]:+.3f}): T* {m['optimal_duration']:.3f} s, "
              f"heuristic {m['heuristic_time_to_goal']:.3f} s, optimal goto "
              f"{m['time_to_goal']:.3f} s, reached {m['success']}; MuJoCo replay "
              f"{mj_err * 1e3:.4f} mm, {'ok' if mj_ok else 'NOT ok'}")
    res["brake_optimal"] = rows
    t_opt = np.array([r["optimum_s"] for r in rows])
    heur = np.array([r["heuristic_s"] for r in rows]) / t_opt
    ogo = np.array([r["optimal_goto_s"] for r in rows]) / t_opt
    tab.add("brakeopt", "pairs reached by goto --planner optimal",
            sum(r["success"] and r["achieved"] for r in rows), f"of {len(rows)}")
    tab.add("brakeopt", "MuJoCo replays at the goal at rest, no passive force, within 30 N m",
            sum(r["mujoco_ok"] for r in rows), f"of {len(rows)}")
    tab.add("brakeopt", "heuristic time / optimum (median)", float(np.nanmedian(heur)), "x")
    tab.add("brakeopt", "heuristic time / optimum (worst)", float(np.nanmax(heur)), "x")
    med = float(np.median(ogo)) if np.all(np.isfinite(ogo)) else float("nan")
    tab.add("brakeopt", "optimal goto time / optimum (median)", med, "x", target="<= 1.3",
            met=bool(med <= 1.3))
    tab.add("brakeopt", "optimal goto time / optimum (worst)", float(np.max(ogo)), "x")
