"""``passivearm reproduce [--out DIR] [--quick] [--only NAME ...] [--list]``.

Runs every registered experiment (:data:`passivearm.experiments.EXPERIMENTS`), printing one
line per experiment with its timing, and writes into DIR (default ``./passivearm-out``):
each figure as PNG and SVG, each run as CSV with its interactive viewer
(``<experiment>_<run>_viewer.html``), one animation per experiment
(``<experiment>_animation.gif``), the singularity maps as CSV and NPZ,
``summary.json`` and, last, the self-contained ``report.html``. Every file is written through
a temporary file and renamed; a previous ``report.html`` and ``summary.json`` are removed
first, so an interrupted run leaves no report that looks complete.

``--jobs N`` (default: 2 where the machine has 2 cores or more) runs the built-in experiments
in N worker processes, each experiment with its figures in one worker, and writes the summary
and the report in the parent, in the registry's order: the same files as a serial run, in
less wall time on 2 cores, and a cold start compiles the kernels of different experiments
at the same time (each compilation announces itself, kernels/cache.py): the experiments are
submitted one at a time as workers free up, the hardware and motion ones first, and one whose
module's first experiment still runs waits while another is available.

No stretch of a run is silent for more than 2 s: a first line on stderr says what runs, and
whenever nothing was printed for 1.8 s a line names the running experiments (silenced, with
the compile notices, by ``PASSIVEARM_COMPILE_NOTICE=0``).
"""

from __future__ import annotations

import os
import shlex
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from passivearm._version import __version__
from passivearm.errors import ConfigError
from passivearm.experiments import EXPERIMENTS, get_experiment
from passivearm.outdir import OutputSet
from passivearm.report import write_experiment, write_report, write_summary

DEFAULT_OUT = "passivearm-out"


def default_jobs() -> int:
    """Worker processes for the CLI: ``$PASSIVEARM_JOBS`` if set, else 2 where the machine
    has at least 2 cores, else 1."""
    env = os.environ.get("PASSIVEARM_JOBS", "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            raise ConfigError(f"PASSIVEARM_JOBS={env!r} is not a whole number; set it to 1, "
                              "2, ...") from None
    return 2 if (os.cpu_count() or 1) >= 2 else 1


def _run_one(name: str, quick: bool, stage, viewers: bool):
    """One experiment and its files in the output set's staging directory (in a worker
    process; also the serial path) -> (result, run s, total s)."""
    t0 = time.perf_counter()
    res = get_experiment(name)(quick=quick)
    t_run = time.perf_counter() - t0
    res.data["elapsed_s"] = t_run
    write_experiment(res, stage, viewers=viewers)
    return res, t_run, time.perf_counter() - t0


def _parallel_ok(func) -> bool:
    """A worker process finds the experiment by its name only if its module is one that
    :func:`~passivearm.experiments.load_experiment_modules` imports."""
    from passivearm.experiments import EXPERIMENT_MODULES

    return getattr(func, "__module__", None) in EXPERIMENT_MODULES


#: modules whose experiments start first on a cold start (docs/performance.md, cold start):
#: the hardware ones compile the longest kernel (hw_rollout_kernel, which compiles the control
#: step inside it), the motion ones the Python law path, which does not need the control
#: step; the paper's experiments, which need it, then load it from the cache instead of
#: compiling it a second time at the same moment in the other worker
_COLD_FIRST = ("passivearm.experiments.hardware", "passivearm.experiments.motion")
#: experiments that go first in their module: short ones that compile the module's kernels,
#: so that its long ones may then run in either worker (model_error's runs take 2-3 s after
#: the hardware rollout's compile; fig4_hardware's sensitivity study 5-9 s)
_LEAD = ("model_error",)


class _Heartbeat:
    """While the experiments run: a line on stderr (:func:`passivearm.kernels.cache.notice`,
    silenced like the compile notices) whenever this process has printed nothing for just
    under :data:`~passivearm.kernels.cache.NOTICE_GAP` seconds, naming the experiments that
    run and for how long, so no stretch of a run (compiling, simulating, drawing) is silent
    for more than 2 s. ``touch()`` after every progress line; ``running`` maps a name to
    its start (``time.monotonic``)."""

    def __init__(self):
        import threading

        from passivearm.kernels.cache import NOTICE_GAP

        self.running: dict[str, float] = {}
        self.gap = max(NOTICE_GAP - 0.2, 0.2)
        self.last = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def touch(self):
        self.last = time.monotonic()

    def _loop(self):
        from passivearm.kernels.cache import notice

        while not self._stop.wait(0.1):
            now = time.monotonic()
            running = dict(self.running)
            if running and now - self.last >= self.gap:
                notice("running " + ", ".join(f"{n} ({now - t0:.0f} s)"
                                              for n, t0 in running.items()))
                self.last = now

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def _interleave(funcs) -> list[str]:
    """Names round-robin over the experiments' modules (each module's in order, those of
    :data:`_LEAD` first, the modules of :data:`_COLD_FIRST` first): experiments of different
    modules use different kernels, so the workers of a cold start compile different kernels
    at the same time rather than the same ones twice."""
    groups: dict[str, list[str]] = {}
    for name, func in sorted(funcs, key=lambda nf: (_COLD_FIRST.index(nf[1].__module__)
                                                    if nf[1].__module__ in _COLD_FIRST
                                                    else len(_COLD_FIRST),
                                                    nf[0] not in _LEAD)):
        groups.setdefault(func.__module__, []).append(name)
    order = []
    while any(groups.values()):
        for names in groups.values():
            if names:
                order.append(names.pop(0))
    return order


def reproduce(out_dir=DEFAULT_OUT, *, quick: bool = False, only=None, progress=None,
              command: str | None = None, viewers: bool = True, jobs: int = 1) -> dict:
    """Run the experiments and write every output into ``out_dir`` (module doc).

    Parameters
    ----------
    out_dir : directory, created if needed.  quick : the experiments' quick mode (coarser
    singularity maps; the time responses are the same).  only : names of the experiments to
    run (default all).  progress : ``f(str)`` for the progress lines (default: print to
    stdout, flushed).  command : the command line recorded in the report.  viewers : write
    each run's interactive viewer and each experiment's animation (report/output.py).
    jobs : worker processes (module doc); experiments registered outside
    :data:`~passivearm.experiments.EXPERIMENT_MODULES` run in this process.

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
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"jobs={jobs!r}: give a whole number of worker processes >= 1")
    with OutputSet(out, expect=["summary.json", "report.html"]) as outs, _Heartbeat() as beat:
        stage = outs.stage
        t_all = time.perf_counter()
        width = max(len(n) for n, _ in funcs)
        done: dict[str, tuple] = {}

        def report_one(name, item):
            res, t_run, t_tot = item
            done[name] = item
            beat.running.pop(name, None)
            stops = [run for run, m in res.metrics.items()
                     if isinstance(m.get("stopped_at"), float)
                     and m["stopped_at"] == m["stopped_at"]]
            extra = f"  (stopped at a singularity: {', '.join(stops)})" if stops else ""
            progress(f"[{len(done)}/{len(funcs)}] {name:<{width}}  {t_run:6.2f} s run, "
                     f"{t_tot - t_run:5.2f} s figures  {res.caption[:60]}...{extra}")
            beat.touch()

        def run_here(name):
            beat.running[name] = time.monotonic()
            report_one(name, _run_one(name, quick, stage, viewers))

        remote = (_interleave([(n, f) for n, f in funcs if _parallel_ok(f)])
                  if jobs > 1 else [])
        if len(remote) < 2:
            remote = []
        local = [n for n, _ in funcs if n not in remote]
        from passivearm.kernels.cache import notice

        # the first line at once (the heartbeat's come after 1.8 s of silence)
        notice(f"running {len(funcs)} experiment{'s' if len(funcs) != 1 else ''}"
               + (f" in {min(jobs, len(remote))} worker processes" if remote else "")
               + f", writing {out}/")
        if remote:
            import multiprocessing
            from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

            from passivearm.kernels import cache

            # the workers compile each kernel once between them (kernels.cache)
            if cache.CACHE_DIR:
                cache.share_compilations(Path(cache.CACHE_DIR) / "compile-locks")
            ctx = multiprocessing.get_context("spawn")
            workers = min(jobs, len(remote))
            module = {n: f.__module__ for n, f in funcs}
            queue = list(remote)
            started: set[str] = set()   # modules whose first experiment has started
            compiling: set[str] = set()  # ... and is still running (compiling, on a cold start)

            def submit_next(pool, pending):
                """Submit the first queued experiment whose module's first experiment is not
                running (that one compiles the module's kernels; the other worker would
                compile them again at the same time), else the first queued."""
                i = next((k for k, n in enumerate(queue) if module[n] not in compiling), 0)
                name = queue.pop(i)
                if module[name] not in started:
                    started.add(module[name])
                    compiling.add(module[name])
                pending[pool.submit(_run_one, name, quick, stage, viewers)] = name
                beat.running[name] = time.monotonic()  # a worker was free: it starts now

            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                pending: dict = {}
                while queue and len(pending) < workers:
                    submit_next(pool, pending)
                try:
                    for name in local:
                        run_here(name)
                    while pending:
                        finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                        for fut in finished:
                            name = pending.pop(fut)
                            compiling.discard(module[name])
                            report_one(name, fut.result())
                        while queue and len(pending) < workers:
                            submit_next(pool, pending)
                except BaseException:  # an error or Ctrl-C: stop the workers now, no waiting
                    for fut in pending:
                        fut.cancel()
                    for proc in list(getattr(pool, "_processes", {}).values()):
                        proc.terminate()
                    raise
        else:
            for name in local:
                run_here(name)
        # the registry's order, whatever order they finished in
        results = [done[name][0] for name, _ in funcs]
        meta = {"passivearm_version": __version__,
                "created": datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC"),
                "command": command or f"passivearm reproduce --out {out}"
                + (" --quick" if quick else ""),
                "quick": bool(quick), "python": sys.version.split()[0],
                "elapsed_s": time.perf_counter() - t_all}
        write_summary(results, stage, meta=meta)
        write_report(results, stage, meta=meta)
        # report.html is the last visible file: a directory with it holds a complete run
        written = outs.commit(summary="report.html")
    for res in results:
        res.figures = {k: [out / p.name for p in v] for k, v in res.figures.items()}
    files = list(written)
    summary, report = out / "summary.json", out / "report.html"
    elapsed = time.perf_counter() - t_all
    progress(f"wrote {len(files)} files to {out}/ in {elapsed:.1f} s; open {report}")
    return {"results": results, "files": files, "report": report, "summary": summary,
            "elapsed_s": elapsed}


def _handler(args) -> int:
    if args.list:
        for name, func in EXPERIMENTS.items():
            doc = (func.__doc__ or "").strip().splitlines()
            print(f"{name:<16} {doc[0] if doc else ''}")
        return 0
    cmd = "passivearm reproduce " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    reproduce(args.out, quick=args.quick, only=args.only, command=cmd.strip(),
              viewers=not args.no_viewers,
              jobs=args.jobs if args.jobs is not None else default_jobs())
    return 0


def _jobs(text: str) -> int:
    import argparse

    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number >= 1")
    return n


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
    p.add_argument("--jobs", type=_jobs, default=None, metavar="N",
                   help="worker processes for the experiments (default: $PASSIVEARM_JOBS, "
                        "else 2 on a machine with 2 or more cores, else 1)")
    p.add_argument("--no-viewers", action="store_true",
                   help="skip the per-run HTML viewers and the animations")
    p.set_defaults(func=_handler)
