"""``passivearm animate RUN.npz --out arm.gif`` and ``passivearm view RUN.npz``.

Both read a run file (:meth:`passivearm.sim.SimResult.to_npz`, or the CSV) and draw it with
the arm it records (``--arm`` names another: ``paper``, a shipped model such as
``spatial6_failed.xml``, or a .urdf/.xml file; it must have the run's joints). A missing or
truncated file, or an arm that did not make the run, is one line on stderr and exit status 2;
the output is written to a temporary file and renamed, so no partial file is left.
"""

from __future__ import annotations

from pathlib import Path


def _load(path):
    from passivearm.errors import ConfigError
    from passivearm.sim.result import SimResult

    p = Path(path)
    if p.suffix not in (".npz", ".csv"):
        raise ConfigError(f"{p}: a run file is a .npz (or .csv) written by passivearm "
                          "(SimResult.to_npz)")
    return SimResult.load(p)


def _animate(args) -> int:
    from passivearm._progress import Progress
    from passivearm.report.animate import animate

    res = _load(args.run)
    out = Path(args.out) if args.out else Path(args.run).with_suffix(".gif")
    bar = None

    def progress(done, total):  # the line starts with the first frame (after the checks)
        nonlocal bar
        if bar is None:
            bar = Progress(f"animate {out.name}", total, "frames", enabled=not args.quiet,
                           heartbeat=True)
        bar.update(done)

    try:
        animate(res, out, arm=args.arm, fps=args.fps, speed=args.speed,
                size=(args.width, args.height), progress=progress)
    finally:
        if bar is not None:
            bar.close()
    print(f"wrote {out}")
    return 0


def _view(args) -> int:
    from passivearm.viewer.html import write_viewer

    res = _load(args.run)
    out = Path(args.out) if args.out else Path(args.run).with_name(
        Path(args.run).stem + "_viewer.html")
    write_viewer(res, out, arm=args.arm)
    print(f"wrote {out}; open it in a browser (no server needed)")
    return 0


def register(subparsers) -> None:
    """Add the ``animate`` and ``view`` subcommands."""
    p = subparsers.add_parser(
        "animate", help="animate a saved run as a GIF or MP4",
        description="Draw a saved run (RUN.npz) frame by frame: links, active and passive "
                    "joints, brake states, the tip's path, the target and the time. MP4 "
                    "needs the 'viz' extra (imageio-ffmpeg).")
    p.add_argument("run", metavar="RUN.npz", help="a run file (SimResult.to_npz)")
    p.add_argument("--out", metavar="FILE", help="arm.gif or arm.mp4 (default RUN.gif)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="run seconds per video second: 1 real time (default), 0.25 slower")
    p.add_argument("--fps", type=float, default=25.0, help="video frames per second")
    p.add_argument("--width", type=int, default=768, help="pixels")
    p.add_argument("--height", type=int, default=576, help="pixels")
    p.add_argument("--arm", metavar="MODEL", default=None,
                   help="the arm that made the run, if the file does not record it: "
                        "'paper', a shipped model (spatial6_failed.xml) or a file")
    p.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    p.set_defaults(func=_animate)
    v = subparsers.add_parser(
        "view", help="write an interactive HTML viewer of a saved run",
        description="Write one self-contained HTML page (no server, no network) with the "
                    "arm at a time slider, play/pause, playback speed, linked plots and, "
                    "for 2-link planar arms, the dynamic-singularity map.")
    v.add_argument("run", metavar="RUN.npz", help="a run file (SimResult.to_npz)")
    v.add_argument("--out", metavar="PAGE.html", help="default RUN_viewer.html")
    v.add_argument("--arm", metavar="MODEL", default=None,
                   help="the arm that made the run, if the file does not record it")
    v.set_defaults(func=_view)
