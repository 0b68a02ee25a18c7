"""``passivearm reproduce [--out DIR] [--quick] [--only NAME ...] [--list]``.

Runs every registered experiment (:data:`passivearm.experiments.EXPERIMENTS`), printing one
line per experiment with its timing, and writes into DIR (default ``./passivearm-out``):
each figure as PNG and SVG, each run as CSV with its interactive viewer
(``<experiment>_<run>_viewer.html``), one animation per experiment
(``<experiment>_animation.gif``), the singularity maps as CSV and NPZ,
``summary.json`` and, last, the self-contained ``report.html``. Every file is written through
a temporary file and renamed; a previous ``report.html`` and ``summary.json`` are removed
first, so an interrupted run leaves no report that looks complete.
"""

from __future__ import annotations

import shlex
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from passivearm import __version__
from passivearm.experiments import EXPERIMENTS, get_experiment
from passivearm.outdir import OutputSet
from passivearm.report import write_experiment, write_report, write_summary

DEFAULT_OUT = "passivearm-out"


def reproduce(out_dir=DEFAULT_OUT, *, quick: bool = False, only=None, progress=None,
              command: str | None = None, viewers: bool = True) -> dict:
    """Run the experiments and write every output into ``out_dir`` (module doc).

    Parameters
    ----------
    out_dir : directory, created if needed.  quick : the experiments' quick mode (coarser
    singularity maps; the time responses are the same).  only : names of the experiments to
    run (default all).  progress : ``f(str)`` for the progress lines (default: print to
    stdout, flushed).  command : the command line recorded in the report.  viewers : write
    each run's interactive viewer and each experiment's animation (report/output.py).

    Returns
    -------
    dict with ``results`` (list of ExperimentResult), ``files`` (every path written),
    ``report`` and ``summary`` (paths), ``elapsed_s``.
    """
    if progress is None:
        def progress(line):
            print(line, flush=True)

    names = list(EXPERIMENTS) if not only else list(only)
    funcs = [(n, get_experiment(n)) for n in names]
    out = Path(out_dir)
    with OutputSet(out, previous=_previous_files) as outs:
        stage = outs.stage
        t_all = time.perf_counter()
        results = []
        width = max(len(n) for n, _ in funcs)
        for i, (name, func) in enumerate(funcs, 1):
            t0 = time.perf_counter()
            res = func(quick=quick)
            t_run = time.perf_counter() - t0
            res.data["elapsed_s"] = t_run
            write_experiment(res, stage, viewers=viewers)
            t_tot = time.perf_counter() - t0
            stops = [run for run, m in res.metrics.items()
                     if isinstance(m.get("stopped_at"), float)
                     and m["stopped_at"] == m["stopped_at"]]
            extra = f"  (stopped at a singularity: {', '.join(stops)})" if stops else ""
            progress(f"[{i}/{len(funcs)}] {name:<{width}}  {t_run:6.2f} s run, "
                     f"{t_tot - t_run:5.2f} s figures  {res.caption[:60]}...{extra}")
            results.append(res)
        meta = {"passivearm_version": __version__,
                "created": datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC"),
                "command": command or f"passivearm reproduce --out {out}"
                + (" --quick" if quick else ""),
                "quick": bool(quick), "python": sys.version.split()[0],
                "elapsed_s": time.perf_counter() - t_all}
        write_summary(results, stage, meta=meta)
        write_report(results, stage, meta=meta)
        # report.html is the last visible file: a directory with it holds a complete run
        names = outs.commit(summary="report.html")
    for res in results:
        res.figures = {k: [out / p.name for p in v] for k, v in res.figures.items()}
    files = list(names)
    summary, report = out / "summary.json", out / "report.html"
    elapsed = time.perf_counter() - t_all
    progress(f"wrote {len(files)} files to {out}/ in {elapsed:.1f} s; open {report}")
    return {"results": results, "files": files, "report": report, "summary": summary,
            "elapsed_s": elapsed}


def _previous_files(out: Path) -> list[str]:
    """Files of an earlier ``reproduce`` run in ``out`` (from its summary.json): every
    experiment's runs, figures and maps, the summary and the report."""
    import json

    data = json.loads((out / "summary.json").read_text())
    names = ["summary.json", "report.html"]
    for exp, d in data.get("experiments", {}).items():
        names += list(d.get("runs", []))
        for files in d.get("figures", {}).values():
            names += list(files)
        names += [p.name for p in out.glob(f"{exp}_*") if p.is_file()]
    return names


def _handler(args) -> int:
    if args.list:
        for name, func in EXPERIMENTS.items():
            doc = (func.__doc__ or "").strip().splitlines()
            print(f"{name:<16} {doc[0] if doc else ''}")
        return 0
    cmd = "passivearm reproduce " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    reproduce(args.out, quick=args.quick, only=args.only, command=cmd.strip(),
              viewers=not args.no_viewers)
    return 0


def register(subparsers) -> None:
    """Add the ``reproduce`` subcommand."""
    p = subparsers.add_parser(
        "reproduce", help="run the paper's experiments and write figures, data and a report",
        description=__doc__.split("\n\n")[1] if __doc__ else None)
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR",
                   help=f"output directory (default ./{DEFAULT_OUT})")
    p.add_argument("--quick", action="store_true",
                   help="quick mode: coarser singularity maps (for tests and a first look)")
    p.add_argument("--only", action="append", metavar="NAME",
                   help="run only this experiment (repeatable); see --list")
    p.add_argument("--list", action="store_true", help="list the experiments and exit")
    p.add_argument("--no-viewers", action="store_true",
                   help="skip the per-run HTML viewers and the animations")
    p.set_defaults(func=_handler)
