"""``passivearm goto X Y``: move the paper's arm's tip to (X, Y) m with the brake and stop.

    passivearm goto 0.1 0.05 --start-x 0.4 --start-y 0 --branch 1 --out runs/goto

writes into ``--out``: ``goto.csv`` (:meth:`~passivearm.sim.SimResult.to_csv`), ``goto.npz``,
``summary.json`` (goal, start, metrics, the planned and the executed phase schedules),
``goto_timeseries.png/.svg`` and ``goto_stick.png/.svg`` (unless ``--no-plot``) and
``goto_viewer.html`` (the interactive viewer, :mod:`passivearm.viewer.html`). Exit status
0 when the goal is reached (tip within 0.1 mm, at rest, torque limit respected), 1 when the
run ends without it, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import json

import numpy as np

from passivearm.control.pid import PIDGains
from passivearm.errors import ConfigError
from passivearm.model.planar import paper_arm
from passivearm.motion.ptp import PTPOptions
from passivearm.motion.run import goto
from passivearm.outdir import OutputSet
from passivearm.sim.result import _jsonable, atomic_write


def register(subparsers) -> None:
    from passivearm.cli._args import add_list

    p = subparsers.add_parser(
        "goto", help="move the tip to (X, Y) with brake point-to-point control",
        description="Move the paper's arm's tip from rest to (X, Y) m and stop there, "
                    "alternating brake-released coupling phases and brake-locked phases.")
    p.add_argument("x", type=float, help="goal x, m")
    p.add_argument("y", type=float, help="goal y, m")
    p.add_argument("--start-x", type=float, default=0.4, help="start tip x, m")
    p.add_argument("--start-y", type=float, default=0.0, help="start tip y, m")
    p.add_argument("--branch", type=int, choices=(-1, 1), default=1,
                   help="inverse-kinematics branch of the start (sign of psi)")
    add_list(p, "--q0", convert=float, metavar="Q",
             help="start joint angles phi psi, rad (instead of --start-x/-y/--branch)")
    p.add_argument("--torque-limit", type=float, default=30.0, help="motor limit, N m")
    p.add_argument("--omega", type=float, default=10.0,
                   help="PID natural frequency, rad/s (triple pole)")
    p.add_argument("--released", choices=("joint", "r"), default="joint",
                   help="controlled coordinate while the brake is released: the passive "
                        "joint angle psi (joint-space coupling) or r")
    p.add_argument("--time-limit", type=float, default=30.0, help="simulated time limit, s")
    p.add_argument("--dt", type=float, default=1e-3, help="control period, s")
    p.add_argument("--out", default="goto-out", help="output directory")
    p.add_argument("--no-plot", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=run)


def run(args) -> int:
    """Handler of ``passivearm goto``."""
    if not (args.torque_limit > 0):
        raise ConfigError(f"--torque-limit must be positive, got {args.torque_limit}")
    if not (args.time_limit > 0 and args.dt > 0):
        raise ConfigError("--time-limit and --dt must be positive")
    if args.q0 is not None and len(args.q0) != 2:
        raise ConfigError(f"--q0 takes the 2 start angles phi psi in rad, got {len(args.q0)} "
                          "values")
    arm = paper_arm(torque_limit=args.torque_limit)
    q0 = (np.array(args.q0, float) if args.q0 is not None else
          arm.inverse_kinematics(args.start_x, args.start_y, branch=args.branch))
    opt = PTPOptions(released=args.released, dt=args.dt,
                     gains=PIDGains.critically_damped(args.omega, 1))
    from passivearm._progress import Progress

    with OutputSet(args.out, expect=["goto.csv", "goto.npz", "summary.json",
                                     "goto_viewer.html"]) as outs:
        with Progress("goto: simulated", None, "s", enabled=not args.quiet,
                      defer=True) as bar:
            result = goto(arm, (args.x, args.y), q0=q0, options=opt,
                          time_limit=args.time_limit, dt_control=args.dt,
                          progress=bar.update)
        stage = outs.stage
        result.result.to_csv(stage / "goto.csv")
        result.result.to_npz(stage / "goto.npz")
        summary = result.summary()
        summary["arm"] = arm.name
        summary["torque_limit_Nm"] = args.torque_limit
        summary["command"] = {k: v for k, v in vars(args).items() if k != "func"}
        if not args.no_plot:
            from passivearm.report.motion import plot_stick, plot_timeseries, save

            figs = save(plot_timeseries(result), stage / "goto_timeseries")
            figs += save(plot_stick(arm, result), stage / "goto_stick")
            summary["figures"] = [p.name for p in figs]
        from passivearm.viewer.html import write_viewer

        viewer = write_viewer(result.result, stage / "goto_viewer.html",
                              title=f"goto ({args.x:g}, {args.y:g}) m")
        summary["viewer"] = viewer.name
        atomic_write(stage / "summary.json",
                     lambda f: json.dump(_jsonable(summary), f, indent=1))
        outs.commit(summary="summary.json")
    out = outs.out
    m = result.metrics
    status = "reached" if m["success"] else "NOT reached"
    print(f"goal ({args.x:g}, {args.y:g}) m {status}: tip error {m['tip_error'] * 1e3:.4f} mm,"
          f" time to goal {m['time_to_goal']:.2f} s, peak torque {m['peak_torque']:.1f} N m, "
          f"{m['brake_cycles']} brake release(s) -> {out}")
    st = result.result.status
    if st is not None and st.events:
        print("\n".join(f"  - {e}" for e in st.events))
    return 0 if m["success"] else 1
