"""``passivearm hardware SCENARIO``, ``passivearm twin SCENARIO`` and ``passivearm compare
RUN SIM`` (docs/hardware.md).

``hardware`` runs the scenario's controller on CAN motors (:func:`passivearm.hardware.
run_hardware`), with the scenario's ``[hardware]`` table as defaults for every option, and
writes the run (``<name>_hardware.csv``, ``.npz``, ``_viewer.html``, ``summary.json``) into
DIR. ``twin`` serves simulated AK motors moving the scenario's arm on a channel until Ctrl-C
(:class:`passivearm.hardware.DigitalTwin`); ``hardware --twin`` serves one in the same process
(python-can's virtual interface reaches only its own process). ``compare`` prints the
differences of two runs and writes their plot (:func:`passivearm.hardware.compare_runs`).
Exit status: 0 the task achieved, 1 not (a safety stop, tracking lost), 2 bad input.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from passivearm.errors import ConfigError


def _config(scn, args):
    return scn.hardware_config(channel=args.can, interface=args.interface,
                               motors=args.motor, encoders=args.encoder, period=args.period)


def _twin_for(scn, config, engine="builtin"):
    from passivearm.hardware import DigitalTwin

    motors = {d.joint: (d.motor_id, d.model) for d in config.devices}
    offsets = {d.joint: d.offset for d in config.devices}
    plant = scn.plant if scn.plant is not None else scn.arm
    return DigitalTwin(plant, motors, channel=config.channel, interface=config.interface,
                       q0=scn.q0, qd0=scn.qd0, dt=config.period, engine=engine,
                       offsets=offsets)


def _hardware(args) -> int:
    from passivearm.hardware import run_hardware
    from passivearm.outdir import OutputSet
    from passivearm.report.output import jsonable
    from passivearm.scenario import load_scenario
    from passivearm.sim.result import atomic_write

    scn = load_scenario(args.scenario)
    config = _config(scn, args)
    duration = args.duration or (scn.hardware or {}).get("duration") or scn.duration
    if args.dry_run and args.duration is None:
        duration = min(duration, 1.0)
    out = Path(args.out) if args.out else Path(f"{scn.name}-hardware-out")
    with OutputSet(out) as outs:  # the directory is checked before any motor is enabled
        twin = _twin_for(scn, config, args.twin).start() if args.twin else None
        try:
            res = run_hardware(scn.controller, config, duration=duration,
                               dry_run=args.dry_run, meta={"scenario": scn.name})
        finally:
            if twin is not None:
                twin.stop()
        stem = f"{scn.name}_hardware"
        stage = outs.stage
        files = [res.to_csv(stage / f"{stem}.csv"), res.to_npz(stage / f"{stem}.npz")]
        if res.t.size:
            from passivearm.viewer.html import write_viewer

            files.append(Path(write_viewer(res, stage / f"{stem}_viewer.html",
                                           title=f"hardware run {scn.name}")))
        text = json.dumps(jsonable({"scenario": scn.name, "source": str(args.scenario),
                                    "hardware": res.meta["hardware"],
                                    "timing": res.meta["timing"],
                                    "missed": res.meta["missed"],
                                    "dry_run": bool(args.dry_run),
                                    "twin": args.twin,
                                    "status": res.status.as_dict(),
                                    "files": [Path(p).name for p in files] + ["summary.json"]}),
                          indent=2, allow_nan=False)
        atomic_write(stage / "summary.json", lambda f: f.write(text + "\n"))
        outs.commit(summary="summary.json")
    tm = res.meta["timing"]
    if tm:
        print(f"{scn.name}: {tm['steps']} periods of {1e3 * config.period:g} ms; period "
              f"p50 {1e3 * tm['period_p50']:.3f} ms, p99 {1e3 * tm['period_p99']:.3f} ms, "
              f"max {1e3 * tm['period_max']:.3f} ms; {tm['overruns']} overrun(s), "
              f"missed answers {res.meta['missed']}; wrote {len(files) + 1} files to {out}/")
    print(res.status.summary())
    return 0 if res.status.achieved else 1


def _twin(args) -> int:
    from passivearm.scenario import load_scenario

    scn = load_scenario(args.scenario)
    config = _config(scn, args)
    twin = _twin_for(scn, config, args.engine)
    names = ", ".join(f"{d.joint}={d.motor_id}:{d.model}" for d in config.devices)
    print(f"twin of {scn.name} on {config.interface} {config.channel}: motors {names}; "
          f"{1e3 * config.period:g} ms per command round on {args.engine}; Ctrl-C stops",
          flush=True)
    t0 = time.monotonic()
    try:
        twin.serve(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        twin.stop()
    print(f"served {time.monotonic() - t0:.1f} s: {twin.steps} steps ({twin.t:.3f} s "
          f"simulated), {twin.frames} frames, {twin.ignored} ignored, "
          f"{twin.passive_commands} non-zero-torque frame(s) to passive joints")
    return 0


def _compare(args) -> int:
    from passivearm.hardware import compare_runs
    from passivearm.sim.result import SimResult

    a, b = SimResult.load(args.run), SimResult.load(args.sim)
    cmp = compare_runs(a, b, labels=(Path(args.run).stem, Path(args.sim).stem))
    print(cmp.summary())
    for lab, r in ((cmp.labels[0], a), (cmp.labels[1], b)):
        if r.status is not None:
            print(f"{lab}: {r.status.message}")
    if args.out:
        from passivearm.outdir import OutputSet
        from passivearm.report.output import jsonable, save_figure
        from passivearm.sim.result import atomic_write

        with OutputSet(Path(args.out)) as outs:
            files = save_figure(comparison_figure(cmp), outs.stage, "compare")
            text = json.dumps(jsonable(cmp.as_dict()), indent=2, allow_nan=False)
            atomic_write(outs.stage / "compare.json", lambda f: f.write(text + "\n"))
            outs.commit(summary="compare.json")
        print(f"wrote {', '.join(p.name for p in files)} and compare.json to {args.out}/")
    return 0


def comparison_figure(cmp):
    """Each signal of both runs (top) and their difference (bottom), one column per kind
    (joint angles, velocities, torques, coordinates)."""
    from passivearm.report.canvas import subplots

    groups = [("q.", "joint angle"), ("qd.", "joint velocity"), ("tau.", "motor torque"),
              ("", "coordinate")]
    cols = []
    for prefix, title in groups:
        idx = [i for i, n in enumerate(cmp.names)
               if (n.startswith(prefix) if prefix else "." not in n)]
        if idx:
            cols.append((title, idx))
    fig, ax = subplots(2, len(cols), figsize=(4 * len(cols), 6), layout="constrained",
                       squeeze=False)
    for c, (title, idx) in enumerate(cols):
        for i in idx:
            line, = ax[0, c].plot(cmp.t, cmp.a[:, i], label=f"{cmp.names[i]} {cmp.labels[0]}")
            ax[0, c].plot(cmp.t, cmp.b[:, i], "--", color=line.get_color(),
                          label=f"{cmp.names[i]} {cmp.labels[1]}")
            ax[1, c].plot(cmp.t, cmp.diff[:, i], color=line.get_color(), label=cmp.names[i])
        unit = cmp.units[idx[0]]
        ax[0, c].set_title(title)
        ax[0, c].set_ylabel(f"[{unit}]")
        ax[1, c].set_ylabel(f"{cmp.labels[0]} - {cmp.labels[1]} [{unit}]")
        ax[1, c].set_xlabel("t [s]")
        ax[0, c].legend(fontsize=6)
        ax[1, c].legend(fontsize=6)
    return fig


def _bus_options(p, *, required_can=False):
    p.add_argument("scenario", metavar="SCENARIO.toml", help="the scenario file")
    p.add_argument("--can", metavar="CHANNEL", default=None,
                   help="CAN channel: can0, vcan0, or a virtual channel's name (default "
                        "hardware.can of the scenario)")
    p.add_argument("--interface", choices=("socketcan", "virtual", "udp_multicast"),
                   default=None, help="python-can interface (default hardware.interface, "
                                      "else socketcan)")
    p.add_argument("--motor", action="append", metavar="JOINT=ID:MODEL", default=None,
                   help="a driven joint's motor, e.g. phi=1:AK80-6-V2 (repeat per motor; "
                        "default the scenario's hardware.motor)")
    p.add_argument("--encoder", action="append", metavar="JOINT=ID:MODEL", default=None,
                   help="a passive joint's motor, kept in zero-torque mode, e.g. "
                        "psi=2:AK80-6-V2 (default hardware.encoder)")
    p.add_argument("--period", type=float, default=None, metavar="S",
                   help="control period in s (default hardware.period, else 0.002)")


def _positive(text):
    try:
        v = float(text)
    except ValueError:
        raise ConfigError(f"--duration {text!r} must be a number of seconds") from None
    if not v > 0 or v != v or v == float("inf"):
        raise ConfigError(f"--duration {text!r} must be a positive number of seconds")
    return v


def register(subparsers) -> None:
    """Add the ``hardware``, ``twin`` and ``compare`` subcommands."""
    p = subparsers.add_parser(
        "hardware", help="run a scenario's controller on CAN motors (AK series, MIT mode)",
        description="Run the scenario's controller on CAN motors (docs/hardware.md): enable "
                    "every motor, run at a fixed period on fresh readings, and disable every "
                    "motor at the end or at the first safety stop (a motor silent for the "
                    "timeout, a joint out of range or too fast, the torque limit needed for "
                    "too long, Ctrl-C). Writes the run as CSV, NPZ, an HTML viewer and "
                    "summary.json. Exit status 2 for bad input, 1 if the task was not "
                    "achieved.")
    _bus_options(p)
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="s (default hardware.duration, else simulation.duration; 1 s at most "
                        "for --dry-run)")
    p.add_argument("--dry-run", action="store_true",
                   help="enable and read every motor and run the controller, but send only "
                        "zero-torque frames (kp = kd = tau = 0)")
    p.add_argument("--twin", nargs="?", const="builtin", choices=("builtin", "mujoco"),
                   default=None,
                   help="serve a digital twin of the scenario's arm on the same channel in "
                        "this process (for the virtual interface; builtin or mujoco engine)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output directory (default ./<name>-hardware-out)")
    p.set_defaults(func=_hardware)
    t = subparsers.add_parser(
        "twin", help="serve simulated AK motors moving a scenario's arm on a CAN channel",
        description="Serve simulated AK motors (MIT mode) on a CAN channel, moving the "
                    "scenario's arm one period per command round on passivearm's engine "
                    "(or MuJoCo), until Ctrl-C or --duration. Use vcan0 (socketcan) or "
                    "udp_multicast to reach another process.")
    _bus_options(t)
    t.add_argument("--engine", choices=("builtin", "mujoco"), default="builtin",
                   help="the simulator that moves the arm")
    t.add_argument("--duration", type=_positive, default=None, metavar="S",
                   help="stop after S s of wall time (default: until Ctrl-C)")
    t.set_defaults(func=_twin)
    c = subparsers.add_parser(
        "compare", help="compare two runs (a hardware run and its simulation)",
        description="Print the RMS and largest difference of every joint angle, velocity, "
                    "torque and logged coordinate between two runs of one arm (RUN - SIM, "
                    "SIM interpolated at RUN's samples); with --out, write compare.png, "
                    "compare.svg and compare.json.")
    c.add_argument("run", metavar="RUN", help="a run file (.npz or .csv), e.g. the hardware's")
    c.add_argument("sim", metavar="SIM", help="the run to compare with, e.g. the simulation's")
    c.add_argument("--out", metavar="DIR", default=None, help="write the plot and numbers here")
    c.set_defaults(func=_compare)
