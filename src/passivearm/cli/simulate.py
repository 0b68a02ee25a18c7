"""``passivearm simulate SCENARIO.toml [--out DIR]``: run a scenario file (schema:
docs/scenario.md) and write its outputs (:func:`passivearm.scenario.run_scenario`)."""

from __future__ import annotations

import sys

from passivearm.scenario import run_scenario


def _handler(args) -> int:
    r = run_scenario(args.scenario, args.out)
    m = r["metrics"]
    ctrl = r["result"].controlled
    from passivearm.sim.result import coordinate_unit

    errs = ", ".join(f"{c}: final error {m[f'{c}.final_error']:.3g} {coordinate_unit(c)}"
                     for c in ctrl if m.get(f"{c}.final_error") is not None)
    t_end = float(r["result"].t[-1]) if r["result"].t.size else 0.0
    print(f"{r['scenario'].name}: simulated {t_end:.3f} s; {errs}; peak torque "
          f"{m['peak_torque'] or 0.0:.3g} N m; wrote {len(r['files'])} files to {r['out_dir']}/")
    st = r["result"].status
    if st is not None:
        print(st.summary())
    if r["stop"]:
        t, mu = r["stop"]
        print(f"passivearm: run stopped at t = {t:.4g} s by a dynamic singularity (measure "
              f"{mu:.3g}); the outputs hold the run up to there. Set control.policy = "
              "'damped' to continue through it", file=sys.stderr)
        return 1
    return 0 if st is None or st.achieved else 1


def register(subparsers) -> None:
    """Add the ``simulate`` subcommand."""
    p = subparsers.add_parser(
        "simulate", help="simulate a scenario described in a TOML file",
        description="Simulate a scenario (schema: docs/scenario.md) and write CSV, NPZ, "
                    "PNG/SVG and summary.json; print the run's status and events. Exit status "
                    "2 for an invalid scenario, 1 if the task was not achieved (tracking "
                    "lost, a dynamic singularity, divergence).")
    p.add_argument("scenario", metavar="SCENARIO.toml", help="the scenario file")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output directory (default ./<name>-out)")
    p.set_defaults(func=_handler)
