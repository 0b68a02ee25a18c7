"""``passivearm advise --model FILE --passive JOINT``: rank what to control on an arm with a
failed motor (:func:`passivearm.analysis.advise.advise`, docs/failed-motor.md)."""

from __future__ import annotations

import numpy as np

from passivearm.analysis.advise import advise, check_torque_limit
from passivearm.errors import ConfigError
from passivearm.model.loading import load


def register(subparsers) -> None:
    """Add the ``advise`` subcommand."""
    from passivearm.cli._args import add_list

    p = subparsers.add_parser(
        "advise", help="rank what to control on an arm with a failed motor",
        description="Rank candidate controlled sets (the end effector's pose, position + "
                    "the orientation the motors allow, searched first; end-effector and "
                    "failed-axis frame coordinates; other motors' joint angles) for an arm "
                    "with one failed "
                    "joint by singularity measure, zero-dynamics stability and torque against "
                    "the limits, then verify the best ones by a closed-loop run (the real "
                    "control period, MuJoCo where the arm has it, the torque limits and every "
                    "joint's range) and rank by what the runs showed (docs/failed-motor.md). "
                    "Needs the 'models' extra. Exit 0 if a verified set holds, 1 if none, 2 "
                    "on bad input.")
    p.add_argument("--model", required=True, help="URDF or MJCF file")
    p.add_argument("--passive", required=True, help="the failed joint")
    p.add_argument("--frame", default=None, help="end-effector frame (default: deepest)")
    add_list(p, "--q0", convert=float, default=None, metavar="Q",
             help="posture, one angle per joint, rad (default: zeros)")
    p.add_argument("--freeze", nargs="*", default=None, metavar="JOINT=VALUE",
                   help="remove joints at fixed values (e.g. fingers)")
    p.add_argument("--region", type=float, default=0.0, help="posture spread, rad")
    p.add_argument("--samples", type=int, default=0, help="postures sampled in the region")
    p.add_argument("--top", type=int, default=10, help="rows to print")
    p.add_argument("--horizon", type=float, default=1.0, help="swing run length, s")
    add_list(p, "--torque-limit", convert=float, default=None, metavar="NM",
             help="the motors' torque limits, N m: one number or one per motor "
                  "(default: the file's)")
    p.add_argument("--verify", type=int, default=3,
                   help="how many of the best sets (and as many pose sets and task sets) "
                        "to verify by a closed-loop run (0: none)")
    p.add_argument("--verify-horizon", type=float, default=10.0,
                   help="length of each verification run, s")
    p.add_argument("--dt-control", type=float, default=1e-3,
                   help="control period of the verification runs, s")
    p.add_argument("--engine", choices=("auto", "mujoco", "builtin"), default="auto",
                   help="engine of the verification runs (auto: MuJoCo where the arm has it)")
    p.add_argument("--json", default=None, help="write the ranking to this JSON file")
    p.set_defaults(func=_run)


def parse_freeze(items) -> dict | None:
    """``["joint=0.01", ...]`` -> {"joint": 0.01}; ConfigError on a malformed item."""
    if not items:
        return None
    out = {}
    for it in items:
        name, sep, val = it.partition("=")
        try:
            out[name] = float(val)
        except ValueError:
            raise ConfigError(f"--freeze takes JOINT=VALUE, got {it!r}") from None
        if not sep or not name:
            raise ConfigError(f"--freeze takes JOINT=VALUE, got {it!r}")
    return out


def load_arm(path, *, passive, freeze=None):
    """The arm by file type (:func:`passivearm.load`); ``freeze`` for URDF files only."""
    if freeze:
        return load(path, passive=passive, freeze=freeze)
    return load(path, passive=passive)


def _run(args) -> int:
    arm = load_arm(args.model, passive=[args.passive], freeze=parse_freeze(args.freeze))
    q0 = np.zeros(arm.n) if args.q0 is None else np.array(args.q0, float)
    if q0.shape != (arm.n,):
        raise ConfigError(f"--q0 needs {arm.n} angles (joints {list(arm.joint_names)}), got "
                          f"{q0.size}")
    lim = check_torque_limit(arm, args.torque_limit)
    adv = advise(arm, q0=q0, frame=args.frame, region=args.region, samples=args.samples,
                 horizon=args.horizon, torque_limit=args.torque_limit, verify=args.verify,
                 verify_horizon=args.verify_horizon, dt_control=args.dt_control,
                 engine=args.engine)
    given = "given" if args.torque_limit is not None else "from the file"
    limits = (f"motors' limits {[float(x) for x in lim]} N m ({given})"
              if np.isfinite(lim).any() else
              "no torque limit in the file; give --torque-limit (percentages are then "
              "not shown)")
    print(f"{args.model}: {arm.n} joints, failed {args.passive}, {limits}, "
          f"{adv.postures} posture(s)")
    print(adv.table(args.top))
    print(adv.why)
    for c in adv.candidates[:3]:
        v = c.verified
        run = ("" if v is None else f"; run: {v.message}; {v.torque_text()}; tool swing "
               f"{1e3 * v.tool_swing:.3g} mm")
        print(f"  {', '.join(c.controlled)}: {c.reason}{run}")
    if args.json:
        adv.to_json(args.json)
        print(f"ranking written to {args.json}")
    if args.verify:
        return 0 if adv.holds else 1
    return 0 if adv.best.tier < 2 else 1
