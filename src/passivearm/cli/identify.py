"""``passivearm identify DATA --arm ARM`` and ``passivearm excite --arm ARM --out FILE``.

identify: least-squares identification (:func:`passivearm.ident.identify`) of the arm's base
parameters from a data file (a CSV/NPZ written by ``passivearm simulate`` or ``excite``, or
a plain CSV of time, joint positions and motor torques, see
:func:`passivearm.ident.estimate.load_record`). Prints the estimates with standard errors,
the condition number and the residual; writes ``identification.json`` and the identified arm
(``arm.toml`` or ``arm.urdf``, loadable by ``passivearm simulate`` as ``arm.file``) into
``--out`` (default ``./identified``).

excite: plans an excitation (:func:`passivearm.ident.excitation`: Fourier references for the
active joints, brake released and locked phases), writes its reference table for the
hardware (``--reference``) and, with ``--out``, simulates it on the arm (or on ``--plant``)
with an optional encoder and writes the data file to identify from.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from passivearm.errors import ConfigError
from passivearm.safetext import csv_row


def _arm(spec: str, passive=None):
    from passivearm.model.armfile import load_arm
    from passivearm.model.planar import paper_arm

    if spec == "paper":
        return paper_arm()
    kw = {"passive": passive} if passive else {}
    return load_arm(spec, **kw)


def _identify(args) -> int:
    from passivearm.ident import identify

    arm = _arm(args.arm, args.passive)
    if args.cutoff is not None and not args.cutoff > 0:
        raise ConfigError(f"--cutoff {args.cutoff}: a positive frequency in Hz")
    from passivearm.model.planar import PlanarArm
    from passivearm.outdir import check_outputs

    check_outputs(args.out, ["identification.json",  # Identification.save's names
                             "arm.toml" if isinstance(arm, PlanarArm) else "arm.urdf"])
    idn = identify(args.data, arm, friction=not args.no_friction,
                   cutoff=args.cutoff or 5.0, decimate=args.decimate)
    files = idn.save(args.out)
    print(f"{'base parameter':48s} {'estimate':>12s} {'std error':>10s}")
    for row in idn.table():
        print(f"{row['parameter']:48s} {row['estimate']:12.6g} {row['std_error']:10.2g}")
    print(f"condition number {idn.condition_number:.3g}, relative residual "
          f"{idn.residual:.3g}, {idn.rows} equations; wrote {', '.join(map(str, files))}")
    return 0


def _excite(args) -> int:
    from passivearm.ident import excitation, run_excitation
    from passivearm.sim.effects import Effects, Sensor
    from passivearm.sim.result import atomic_write

    arm = _arm(args.arm, args.passive)
    exc = excitation(arm, duration=args.duration, period=args.period,
                     harmonics=args.harmonics, amplitude=args.amplitude,
                     released=args.released, locked=args.locked, seed=args.seed)
    if args.reference is None and args.out is None:
        raise ConfigError("give --reference FILE (the plan for the hardware) and/or --out FILE "
                          "(a simulated record)")
    if args.reference is not None:
        t = np.arange(0.0, exc.duration + 1e-9, 1e-3)
        Y = np.array([exc.reference(tk)[0] for tk in t])
        lk = np.zeros((t.size, len(arm.actuation.brakes)))
        for ev in exc.brake_schedule:
            j = list(arm.actuation.brakes).index(arm.joint_index(ev.joint))
            lk[t >= ev.t - 1e-12, j] = 1.0 if ev.locked else 0.0
        head = ["t [s]"] + [f"{arm.joint_names[i]}_ref [rad]" for i in arm.actuation.active]
        head += [f"{arm.joint_names[i]}_locked [bool]" for i in arm.actuation.brakes]

        def write(f):
            f.write(csv_row(head))
            np.savetxt(f, np.column_stack([t, Y, lk]), delimiter=",", fmt="%.10g")

        atomic_write(Path(args.reference), write)
        print(f"wrote the excitation plan ({exc.duration:g} s) to {args.reference}")
    if args.out is not None:
        plant = _arm(args.plant, args.passive) if args.plant else arm
        eff = None
        if args.counts or args.noise:
            eff = Effects(sensor=Sensor(counts_per_rev=args.counts or None,
                                        noise=args.noise or 0.0))
        from passivearm._progress import Progress

        with Progress("excite: simulating", exc.duration, "s", enabled=not args.quiet,
                      defer=True) as bar:
            res = run_excitation(plant, exc, effects=eff, rng=np.random.default_rng(args.seed),
                                 progress=bar.update)
        res.to_csv(args.out)
        print(f"simulated the excitation on {getattr(plant, 'name', 'the arm')} and wrote "
              f"{args.out}")
    return 0


def register(subparsers) -> None:
    """Add the ``identify`` and ``excite`` subcommands."""
    from passivearm.cli._args import add_list

    p = subparsers.add_parser(
        "identify", help="identify an arm's dynamic parameters from recorded data",
        description="Least-squares identification of the base parameters (docs/method.md "
                    "section 12) from motor torques and measured positions. Exit 2 for bad "
                    "input.")
    p.add_argument("data", metavar="DATA", help="CSV or NPZ data file")
    p.add_argument("--arm", required=True,
                   help="'paper', or an arm file (.toml planar arm, .urdf, .xml MJCF) giving "
                        "the kinematics and the prior")
    add_list(p, "--passive", default=None, metavar="JOINT", help="passive joints (URDF/MJCF)")
    p.add_argument("--out", default="identified", metavar="DIR",
                   help="output directory (default ./identified)")
    p.add_argument("--cutoff", type=float, default=None,
                   help="zero-phase low-pass corner, Hz (default 5)")
    p.add_argument("--decimate", type=int, default=4, help="use every k-th sample")
    p.add_argument("--no-friction", action="store_true",
                   help="do not identify viscous and Coulomb friction")
    p.set_defaults(func=_identify)
    e = subparsers.add_parser(
        "excite", help="plan (and simulate) an identification excitation",
        description="Fourier-series references for the active joints with brake released "
                    "and locked phases (docs/method.md section 13).")
    e.add_argument("--arm", required=True, help="'paper' or an arm file")
    add_list(e, "--passive", default=None, metavar="JOINT", help="passive joints (URDF/MJCF)")
    e.add_argument("--plant", default=None, help="simulate on this arm instead (model error)")
    e.add_argument("--reference", default=None, metavar="FILE",
                   help="write the reference table for the hardware (CSV)")
    e.add_argument("--out", default=None, metavar="FILE", help="write a simulated record (CSV)")
    e.add_argument("--duration", type=float, default=40.0, help="length of the excitation, s")
    e.add_argument("--period", type=float, default=10.0, help="Fourier fundamental period, s")
    e.add_argument("--harmonics", type=int, default=5, help="Fourier harmonics per joint")
    e.add_argument("--amplitude", type=float, default=0.6, help="rad")
    e.add_argument("--released", type=float, default=7.0, help="released phase, s")
    e.add_argument("--locked", type=float, default=3.0, help="locked phase, s (0: none)")
    e.add_argument("--seed", type=int, default=0, help="seed of the random phases and noise")
    e.add_argument("--counts", type=float, default=0.0,
                   help="simulated encoder counts per revolution (0: exact)")
    e.add_argument("--noise", type=float, default=0.0, help="position noise std, rad")
    e.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    e.set_defaults(func=_excite)
