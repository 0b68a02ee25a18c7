"""``passivearm export-c``: write a coupling controller as dependency-free C99.

    passivearm export-c SCENARIO.toml --out DIR           # arm, gains, reference of a scenario
    passivearm export-c --arm paper --controlled y --target 0.05 --torque-limit 40 --out DIR
    passivearm export-c --arm arm.urdf --passive j5 --controlled tool.x tool.y tool.z j1 j2 \
        --policy damped --out DIR                        # no --target: reference given per call

Exit status 2 for bad input (an arm the symbolic model does not support, a number of
controlled coordinates other than the motors', an output directory holding other files, a
missing extra); nothing is left behind then. See docs/codegen.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from passivearm.model.base import Arm


def controller_from_args(args):
    """The CouplingController that the arguments describe (module doc)."""
    from passivearm.control import CouplingController, PIDGains, SingularityPolicy, Step
    from passivearm.errors import ConfigError

    if args.scenario:
        if args.arm:
            raise ConfigError("give a scenario file or --arm, not both")
        from passivearm.scenario import load_scenario

        return load_scenario(args.scenario).controller
    if not args.arm:
        raise ConfigError("give a scenario file (SCENARIO.toml) or --arm paper|FILE.urdf|"
                          "FILE.xml with --controlled")
    passive = args.passive
    tl = args.torque_limit
    if tl is not None and len(tl) == 1:
        tl = tl[0]
    if args.arm == "paper":
        from passivearm.model.planar import paper_arm

        kw = {} if passive is None else {"passive": passive}
        arm: Arm = paper_arm(torque_limit=tl, **kw)
    elif args.arm.endswith(".urdf"):
        from passivearm.model.urdf import load_urdf

        arm = load_urdf(args.arm, passive=passive, torque_limit=tl)
    elif args.arm.endswith(".xml"):
        from passivearm.model.mjcf import load_mjcf

        arm = load_mjcf(args.arm, passive=passive, torque_limit=tl)
    else:
        raise ConfigError(f"--arm {args.arm!r}: give 'paper', a .urdf or an MJCF .xml file")
    controlled = args.controlled
    if not controlled:
        raise ConfigError(f"--controlled is required: {arm.actuation.r} coordinate name(s), "
                          "space-separated (e.g. y, or tip.x tip.y)")
    ref = None if args.target is None else Step(args.target)
    gains = PIDGains.critically_damped(args.omega, arm.actuation.r,
                                       integral=not args.no_integral,
                                       integral_limit=args.integral_limit)
    policy = SingularityPolicy(args.policy, threshold=args.threshold, damping=args.damping)
    return CouplingController(arm, controlled, reference=ref, gains=gains, policy=policy)


def _handler(args) -> int:
    from passivearm._optional import require

    require("casadi", "codegen", "passivearm export-c")  # one line and exit 2 if missing
    from passivearm.codegen.export import export_c

    ctrl = controller_from_args(args)
    q0 = None
    if args.q0 is not None:
        from passivearm.errors import ConfigError

        q0 = args.q0
        if len(q0) != ctrl.arm.n:
            raise ConfigError(f"--q0 needs {ctrl.arm.n} joint positions (joints "
                              f"{list(ctrl.arm.joint_names)}), got {len(q0)}")
    out = export_c(ctrl, args.out, prefix=args.prefix, precision=args.precision, q0=q0)
    print(f"wrote {out}/: {args.prefix}.h/.c"
          + (f", {args.prefix}_f32.h/.c" if args.precision != "double" else "")
          + ", example_loop.c, README.md, manifest.json")
    return 0


def register(subparsers) -> None:
    """Add the ``export-c`` subcommand."""
    from passivearm.cli._args import add_list

    p = subparsers.add_parser(
        "export-c", help="write a coupling controller as dependency-free C99",
        description="Export a coupling controller (reference, eq 9 with anti-windup, the "
                    "stacked law, the singularity policy, torque saturation) as C99 generated "
                    "from the symbolic model. Exit status 2 on bad input. See docs/codegen.md.")
    p.add_argument("scenario", nargs="?", metavar="SCENARIO.toml",
                   help="take arm, controlled coordinates, gains, policy and reference from "
                        "a scenario file (docs/scenario.md)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output directory (new or empty, or a previous export)")
    p.add_argument("--arm", help="'paper', a URDF (.urdf) or MJCF (.xml) file")
    add_list(p, "--passive", metavar="JOINT", help="passive joints (default: the file's)")
    add_list(p, "--controlled", metavar="NAME", help="controlled coordinates, one per motor")
    add_list(p, "--target", convert=float, metavar="Y",
             help="step reference target(s); without it the C takes the reference at each "
                  "call (example_loop.c holds y at its start value)")
    p.add_argument("--omega", type=float, default=10.0,
                   help="critically damped gains at this frequency, rad/s (default 10)")
    p.add_argument("--no-integral", action="store_true", help="no integral term in eq (9)")
    p.add_argument("--integral-limit", type=float, default=float("inf"),
                   help="bound on |K_i z| (anti-windup), units of ydd")
    p.add_argument("--policy", default="raise", choices=("raise", "damped", "saturate"),
                   help="singularity policy")
    p.add_argument("--threshold", type=float, default=1e-3, help="singularity threshold on |mu|")
    p.add_argument("--damping", type=float, default=0.05, help="largest damping lambda")
    add_list(p, "--torque-limit", convert=float, metavar="N_M", help="motor limit(s), N m")
    p.add_argument("--precision", default="both", choices=("both", "double", "float"),
                   help="which controllers to write")
    p.add_argument("--prefix", default="pa", help="C symbol prefix (default pa: pa_step)")
    add_list(p, "--q0", convert=float, metavar="Q",
             help="start posture of example_loop.c's simulated arm, rad or m (default: a "
                  "regular posture the exporter finds)")
    p.set_defaults(func=_handler)
