"""``passivearm robustness``: the robustness benchmark on a Dask cluster.

    passivearm robustness --quick --workers 2 --out robust-out
    passivearm robustness --controllers coupling_y ptp --perturbations torque_noise \\
        --size torque_noise=0.05,0.2,1 --scheduler tcp://10.0.0.5:8786 --seed 1

writes into ``--out``: ``chunks/`` (one file per finished chunk: an interrupted run resumes
from them, a rerun recomputes nothing), ``results.csv``, ``summary.json`` and
``report.html`` (docs/robustness.md). Exit 0 when the sweep finished, 2 on bad input (one
line on stderr, nothing written).
"""

from __future__ import annotations

from passivearm.errors import ConfigError


def _sizes(items) -> dict:
    out = {}
    for it in items or ():
        name, sep, vals = it.partition("=")
        if not sep:
            raise ConfigError(f"--size {it!r}: write NAME=V1,V2,... (e.g. torque_noise=0.1,1)")
        try:
            out[name] = [float(v) for v in vals.split(",") if v.strip()]
        except ValueError:
            raise ConfigError(f"--size {it!r}: sizes must be numbers") from None
    return out


def register(subparsers) -> None:
    from passivearm.cli._args import add_list
    from passivearm.robustness.spec import CONTROLLERS, PERTURBATIONS

    p = subparsers.add_parser(
        "robustness", help="success rate of every controller under perturbations (Dask)",
        description="Sweep seeded rollouts of each controller under model error, sensor, "
                    "actuator and brake perturbations; report success rates, robustness "
                    "scores and the point-to-point workspace map. Needs the 'robust' extra.")
    add_list(p, "--controllers", metavar="NAME",
             help=f"controllers (default all): {', '.join(CONTROLLERS)}")
    add_list(p, "--perturbations", metavar="NAME",
             help="perturbations (default all): model_error (all parameters), "
                  + ", ".join(PERTURBATIONS))
    p.add_argument("--size", action="append", metavar="NAME=V1,V2",
                   help="sizes of one perturbation (repeatable)")
    p.add_argument("--samples", type=int, help="rollouts per cell (default per controller)")
    p.add_argument("--workspace", type=int,
                   help="goals per side of the point-to-point map grid (default 4; quick 1)")
    p.add_argument("--out", default="robust-out", help="output directory")
    p.add_argument("--quick", action="store_true",
                   help="one size per perturbation, fewer samples per cell")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None,
                   help="local Dask worker processes, one thread each (default: one per CPU;"
                        " 0: run in this process without Dask)")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="use the Dask cluster at this scheduler address")
    p.add_argument("--connect-timeout", type=float, default=20.0,
                   help="seconds to reach the scheduler")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--chunk-size", type=int, default=None,
                   help="rollouts per chunk (default per controller: 128 compiled, 1 "
                        "readable)")
    p.add_argument("--quiet", "--no-progress", dest="no_progress", action="store_true",
                   help="no progress line")
    p.set_defaults(func=run)


def run(args) -> int:
    """Handler of ``passivearm robustness``."""
    from passivearm.robustness.run import run_sweep
    from passivearm.robustness.spec import SweepSpec

    if not (args.connect_timeout > 0):
        raise ConfigError(f"--connect-timeout must be positive, got {args.connect_timeout}")
    spec = SweepSpec.build(args.controllers, args.perturbations,
                           seed=args.seed, quick=args.quick, sizes=_sizes(args.size),
                           samples=args.samples, workspace=args.workspace,
                           chunk_size=args.chunk_size)
    res = run_sweep(spec, out=args.out, workers=args.workers, scheduler=args.scheduler,
                    progress=not args.no_progress, connect_timeout=args.connect_timeout)
    sc = ", ".join(f"{c} {v:.2f}" for c, v in res.scores.items())
    tm = res.timings
    print(f"{len(res.rows)} rollouts ({res.computed} chunks computed, {res.stored} from the "
          f"store) in {res.wall:.1f} s (start {tm.get('startup', 0):.1f} s, chunks "
          f"{tm.get('compute', 0):.1f} s, report {tm.get('report', 0):.1f} s); robustness "
          f"scores: {sc} -> {res.files['html']}")
    return 0
