"""Minimum-time brake point-to-point on the paper's arm (30 N m): on seeded start/goal pairs
(:func:`passivearm.motion.optimal_goto.benchmark_pairs`, goals on both sides of the singular
band), the heuristic planner's executed time to goal over the optimum T* (the shortest
optimised duration found, :func:`~passivearm.motion.optimal_goto.optimal_plan`), and the time
to goal of ``goto(planner="optimal")`` executed in closed loop over T* (target of issue 27:
<= 1.3 at the median). Times are simulated seconds, not CPU time."""

from __future__ import annotations

import numpy as np


def bench_brakeopt(tab, quick: bool, res: dict) -> None:
    from passivearm.model.planar import paper_arm
    from passivearm.motion.optimal_goto import benchmark_pairs
    from passivearm.motion.run import goto

    print("minimum-time brake point-to-point (paper's arm, 30 N m): heuristic and optimal goto")
    arm = paper_arm(torque_limit=30.0)
    rows = []
    for q0, goal in benchmark_pairs(arm, 6 if quick else 14, seed=0):
        run = goto(arm, goal, q0=q0, planner="optimal", margin=0.5)
        m = run.metrics
        rows.append({"q0": q0.tolist(), "goal": list(goal), "optimum_s": m["optimal_duration"],
                     "heuristic_s": m["heuristic_time_to_goal"],
                     "optimal_goto_s": m["time_to_goal"], "success": bool(m["success"]),
                     "achieved": bool(run.result.status.achieved)})
        print(f"    goal ({goal[0]:+.3f}, {goal[1]:+.3f}): T* {m['optimal_duration']:.3f} s, "
              f"heuristic {m['heuristic_time_to_goal']:.3f} s, optimal goto "
              f"{m['time_to_goal']:.3f} s, reached {m['success']}")
    res["brake_optimal"] = rows
    t_opt = np.array([r["optimum_s"] for r in rows])
    heur = np.array([r["heuristic_s"] for r in rows]) / t_opt
    ogo = np.array([r["optimal_goto_s"] for r in rows]) / t_opt
    tab.add("brakeopt", "pairs reached by goto --planner optimal",
            sum(r["success"] and r["achieved"] for r in rows), f"of {len(rows)}")
    tab.add("brakeopt", "heuristic time / optimum (median)", float(np.nanmedian(heur)), "x")
    tab.add("brakeopt", "heuristic time / optimum (worst)", float(np.nanmax(heur)), "x")
    med = float(np.median(ogo)) if np.all(np.isfinite(ogo)) else float("nan")
    tab.add("brakeopt", "optimal goto time / optimum (median)", med, "x", target="<= 1.3",
            met=bool(med <= 1.3))
    tab.add("brakeopt", "optimal goto time / optimum (worst)", float(np.max(ogo)), "x")
