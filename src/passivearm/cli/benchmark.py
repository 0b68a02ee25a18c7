"""``passivearm benchmark realaigym``: a controller on the RealAIGym pendubot / acrobot board.

    passivearm benchmark realaigym --system pendubot --controller trajopt_tvlqr --out rag-out
    passivearm benchmark realaigym --system acrobot --controller trajopt_tvlqr --robustness \\
        --values 5 --workers 2 --out rag-out

writes into ``--out``: ``sim_swingup.csv`` (the benchmark's trajectory CSV), ``summary.json``
(every criterion, the v2 RealAI score, the published best; with ``--robustness`` each test's
score, the overall score and how many runs the sweep made), with ``--robustness``
``robustness.csv`` (test, level, success: one row per run) and prints one line per board
beside the published best (docs/optimal.md). Exit 2 on bad input (one line on stderr,
nothing written).
"""

from __future__ import annotations

import json

from passivearm.errors import ConfigError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "benchmark", help="score a controller on a public benchmark (RealAIGym)",
        description="Run a controller on the RealAIGym pendubot or acrobot (simulation v2: "
                    "its model, 2 ms RK4, 10 s, 6 N m), write the benchmark's trajectory "
                    "CSV, every criterion and the RealAI score beside the published best; "
                    "with --robustness also the six robustness tests. Needs the 'codegen' "
                    "extra (CasADi).")
    p.add_argument("suite", choices=("realaigym",), help="the benchmark: realaigym")
    p.add_argument("--system", choices=("pendubot", "acrobot"), default="pendubot",
                   help="which joint is driven: pendubot (shoulder), acrobot (elbow)")
    p.add_argument("--controller", default="trajopt_tvlqr",
                   help="controller name: trajopt_tvlqr, trajopt_tvlqr_recover, "
                        "coupling_energy")
    p.add_argument("--robustness", action="store_true",
                   help="also run the robustness board (722 runs of 10 s at full size)")
    p.add_argument("--values", type=int, default=None,
                   help="reduced sweep: this many values per grid (default: all 21)")
    p.add_argument("--repetitions", type=int, default=10,
                   help="runs per noise level (10 on the board)")
    p.add_argument("--perturbations", type=int, default=50,
                   help="random perturbation profiles (50 on the board)")
    p.add_argument("--workers", type=int, default=1,
                   help="Dask worker processes for the robustness sweep (1: no Dask)")
    p.add_argument("--seed", type=int, default=0, help="seed of the robustness sweep (0)")
    p.add_argument("--out", default="realaigym-out",
                   help="output directory (default: realaigym-out)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Handler of ``passivearm benchmark``."""
    import numpy as np

    from passivearm.outdir import OutputSet
    from passivearm.realaigym import (
        CONTROLLERS,
        PUBLISHED_BEST,
        Parameters,
        build_controller,
        criteria,
        realai_score,
        simulate,
    )
    from passivearm.realaigym.score import published_table

    if args.controller not in CONTROLLERS:
        raise ConfigError(f"--controller {args.controller!r}: use one of "
                          f"{', '.join(CONTROLLERS)}")
    if args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    if args.values is not None and not 2 <= args.values <= 21:
        raise ConfigError(f"--values must be between 2 and 21, got {args.values}")
    if args.repetitions < 1 or args.perturbations < 1:
        raise ConfigError("--repetitions and --perturbations must be at least 1")
    params = Parameters(system=args.system)
    with OutputSet(args.out) as outs:
        ctrl = build_controller(args.controller, params)
        traj = simulate(ctrl, params)
        traj.write_csv(outs.stage / "sim_swingup.csv")
        crit = criteria(traj.t, traj.x, traj.u, params)
        score = realai_score(crit)
        best = PUBLISHED_BEST[args.system]
        summary = {"benchmark": "realaigym simulation v2", "system": args.system,
                   "controller": args.controller, "criteria": crit, "realai_score": score,
                   "published_best": {k: {"score": v[0], "controller": v[1]}
                                      for k, v in best.items()},
                   "published_table": published_table(args.system)}
        lines = [f"{args.system} {args.controller}: RealAI score {score:.3f} "
                 f"(published best {best['performance'][0]:.3f}, {best['performance'][1]}); "
                 f"swing-up {crit['swingup_time']:.2f} s, energy {crit['energy']:.2f}, "
                 f"torque cost {crit['torque_cost']:.2f}, smoothness "
                 f"{crit['torque_smoothness']:.3f}, velocity cost {crit['velocity_cost']:.2f}"]
        if args.robustness:
            from passivearm.realaigym.robustness import run_robustness

            rob, results = run_robustness(ctrl, params, np.random.default_rng(args.seed),
                                          values=args.values, repetitions=args.repetitions,
                                          n_perturbations=args.perturbations,
                                          workers=args.workers)
            with open(outs.stage / "robustness.csv", "w") as f:
                f.write("test,level,success\n")
                f.writelines(f"{t},{lv},{int(ok)}\n" for t, lv, ok in results)
            full = (args.values is None and args.repetitions == 10
                    and args.perturbations == 50)
            summary["robustness"] = {**rob, "runs": len(results), "full_board": full,
                                     "seed": args.seed}
            tests = ", ".join(f"{k} {100 * v:.1f}" for k, v in rob.items() if k != "overall")
            lines.append(f"{args.system} {args.controller}: robustness {rob['overall']:.3f} "
                         f"(published best {best['robustness'][0]:.3f}, "
                         f"{best['robustness'][1]}) [{tests} %; {len(results)} runs"
                         f"{'' if full else ', a REDUCED sweep'}]")
        (outs.stage / "summary.json").write_text(json.dumps(summary, indent=1))
        from passivearm.realaigym.report import report_html

        (outs.stage / "report.html").write_text(report_html(summary), encoding="utf-8")
        outs.commit(summary="summary.json")
    for line in lines:
        print(line)
    return 0
