"""A scenario built from its checked tables: the arm, the initial state, the controller,
the reference, the effects and model error (:func:`parse_scenario`, :func:`load_scenario`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from passivearm._files import loads_toml
from passivearm.control import (
    ConstantVelocity,
    CouplingController,
    PIDGains,
    Ramp,
    Samples,
    SingularityPolicy,
    Step,
    Trapezoid,
)
from passivearm.errors import ConfigError, DynamicSingularityError, PassiveArmError
from passivearm.model.armfile import load_arm
from passivearm.model.perturb import Normal, Uniform, perturb
from passivearm.model.planar import PlanarArm, paper_arm
from passivearm.scenario.schema import (
    _ACTUATOR,
    _ARM,
    _BRAKE,
    _BRAKE_FX,
    _COMPUTATION,
    _CONTROL,
    _DISTURBANCE,
    _FRICTION,
    _HARDWARE,
    _INITIAL,
    _PAPER_ONLY_OVERRIDES,
    _REF_TYPES,
    _REFERENCE,
    _SENSOR,
    _SIMULATION,
    _TOP,
    _Checker,
    _vector_or_inf,
)
from passivearm.sim import BrakeEvent, simulate
from passivearm.sim.effects import Actuator, Brake, Disturbance, Effects, Friction, Sensor
from passivearm.sim.timing import MEMORY_BUDGET, control_steps, control_timing, record_plan


def _effects(src, config, arm, dt):
    """The hardware effects of a scenario (docs/scenario.md), or None if none is given."""
    def build(section, cls, keys, table, inf_keys=()):
        c = _Checker(src, section, table, dict.fromkeys(keys, ""))
        kw = {}
        for k in keys:
            if k in table:
                v = _vector_or_inf(c, k) if k in inf_keys else c.vector(k)
                kw[k] = v[0] if len(v) == 1 else v
        return c.wrap(None, lambda: cls(**kw))

    parts = {}
    if "friction" in config:
        parts["friction"] = build("friction", Friction, _FRICTION, config["friction"])
    if "actuator" in config:
        parts["actuator"] = build("actuator", Actuator, _ACTUATOR, config["actuator"],
                                  inf_keys=("torque_limit", "rate_limit"))
    if "brake" in config:
        parts["brake"] = build("brake", Brake, _BRAKE_FX, config["brake"],
                               inf_keys=("holding_torque", "kinetic_torque"))
    dist = config.get("disturbance", [])
    if not isinstance(dist, list):
        raise ConfigError(f"{src}: disturbance must be an array of tables [[disturbance]]")
    ds = []
    for i, d in enumerate(dist):
        c = _Checker(src, f"disturbance[{i}]", d, _DISTURBANCE)
        kw = {"t0": c.number("t0", 0.0), "t1": c.number("t1", math.inf)}
        if c.has("torque"):
            kw["torque"] = c.number("torque")
            j = c.get("joint")
            if j is None:
                c.fail("joint", None, "is required with torque")
            c.wrap("joint", lambda j=j: arm.joint_index(j))
            kw["joint"] = j
        if c.has("force"):
            kw["force"] = c.vector("force", scalar_ok=False)
            kw["frame"] = c.string("frame", "tip")
        ds.append(c.wrap(None, lambda kw=kw: Disturbance(**kw)))
    if ds:
        parts["disturbances"] = tuple(ds)
    if "sensor" in config:
        t = config["sensor"]
        c = _Checker(src, "sensor", t, _SENSOR)
        kw = {}
        for k in ("resolution", "counts_per_rev", "noise", "bias", "velocity_noise",
                  "velocity_bias"):
            if k in t:
                v = c.vector(k)
                kw[k] = v[0] if len(v) == 1 else v
        kw["velocity"] = c.string("velocity", "measured",
                                  choices=("measured", "difference", "kalman"))
        if c.has("cutoff"):
            kw["cutoff"] = c.number("cutoff", positive=True)
        if c.has("acceleration_std"):
            kw["acceleration_std"] = c.number("acceleration_std", positive=True)
        parts["sensor"] = c.wrap(None, lambda: Sensor(**kw))
    if "computation" in config:
        c = _Checker(src, "computation", config["computation"], _COMPUTATION)
        parts["delay"] = c.integer("delay", 0, minimum=0)
        parts["jitter"] = c.number("jitter", 0.0, nonneg=True)
        if parts["jitter"] >= dt:
            c.fail("jitter", parts["jitter"], f"must be shorter than simulation.dt = {dt} s")
    if not parts:
        return None
    eff = Effects(**parts)
    try:
        eff.check(arm, dt)
    except ConfigError as e:
        raise ConfigError(f"{src}: {e}") from None
    return eff


def _model_error(src, table, arm, seed):
    """The plant of a [model_error] table: the arm with its parameters scaled (the controller
    keeps the [arm] model)."""
    if not isinstance(table, dict):
        raise ConfigError(f"{src}: [model_error] must be a table")
    spec = {}
    for key, v in table.items():
        where = f"model_error.{key}"
        if isinstance(v, dict):
            c = _Checker(src, f"model_error.{key}", v, {"distribution": "", "low": "",
                                                         "high": "", "mean": "", "std": ""})
            kind = c.string("distribution", required=True, choices=("uniform", "normal"))
            if kind == "uniform":
                spec[key] = c.wrap(None, lambda c=c: Uniform(c.number("low", required=True),
                                                             c.number("high", required=True)))
            else:
                spec[key] = c.wrap(None, lambda c=c: Normal(c.number("mean", 1.0),
                                                            c.number("std", required=True,
                                                                     nonneg=True)))
        elif isinstance(v, bool) or not isinstance(v, (int, float, list)):
            raise ConfigError(f"{src}: {where} = {v!r}: a factor, a list of factors, or "
                              "{distribution = 'uniform', low = .., high = ..}")
        else:
            spec[key] = v
    if seed is None and any(isinstance(v, (Uniform, Normal)) for v in spec.values()):
        raise ConfigError(f"{src}: [model_error] draws random factors: give seed = <integer> "
                          "at the top level")
    rng = np.random.default_rng([0 if seed is None else seed, 1])
    try:
        return perturb(arm, spec, rng=rng)
    except PassiveArmError as e:
        raise ConfigError(f"{src}: [model_error]: {e}") from None


@dataclass
class Scenario:
    """A parsed scenario: everything :func:`passivearm.sim.simulate` needs.

    Attributes
    ----------
    name : output stem.  arm : the plant (and the controller's model).  controller :
    :class:`~passivearm.CouplingController`.  q0, qd0 : (n,) rad, rad/s.  duration,
    dt_control : s.  substeps : RK4 steps per control period.  locked : joints locked at 0.
    brake_schedule : list of :class:`~passivearm.sim.BrakeEvent`.  log : coordinates to record.
    reference_type : the ``reference.type``.  config : the file's content as read.
    plant : the simulated arm (``arm`` unless [model_error] perturbs it).
    effects : :class:`~passivearm.sim.effects.Effects` or None.  seed : the run's seed.
    """

    name: str
    arm: Any
    controller: Any
    q0: np.ndarray
    qd0: np.ndarray
    duration: float
    dt_control: float
    substeps: int
    locked: list
    brake_schedule: list
    log: list[str]
    reference_type: str
    config: dict = field(default_factory=dict)
    plant: Any = None
    effects: Any = None
    seed: int | None = None
    hardware: dict | None = None

    def hardware_config(self, **overrides):
        """The :class:`passivearm.hardware.HardwareConfig` of the ``[hardware]`` table with
        ``overrides`` (the CLI's options: ``channel``, ``interface``, ``motors``,
        ``encoders`` as ``"joint=ID:MODEL"`` lists, ``period``; None keeps the table's);
        ConfigError naming what is missing."""
        return hardware_config(self.hardware or {}, source=self.config.get("name", self.name),
                               arm=self.arm, **overrides)

    def run(self):
        """Simulate; returns (SimResult, stop) with stop = (t, measure) if the run stopped
        at a dynamic singularity (policy ``"raise"``), else None."""
        try:
            rng = None if self.seed is None else np.random.default_rng(self.seed)
            res = simulate(self.plant if self.plant is not None else self.arm,
                           self.controller, q0=self.q0, qd0=self.qd0,
                           duration=self.duration, dt_control=self.dt_control,
                           substeps=self.substeps, locked=self.locked or None,
                           brake_schedule=self.brake_schedule, log=self.log,
                           meta={"scenario": self.name}, effects=self.effects, rng=rng)
            return res, None
        except DynamicSingularityError as e:
            return e.result, (float(e.result.t[-1]) if e.result.t.size else 0.0,
                              float(e.measure))


def _joint_map(c, k, arm, check):
    """A {joint = value} table of [hardware], each joint one of the arm's."""
    v = c.get(k)
    if v is None:
        return {}
    if not isinstance(v, dict):
        c.fail(k, v, "must be a table {joint = value}, e.g. {phi = ...}")
    for j, x in v.items():
        if j not in arm.joint_names:
            c.fail(k, v, f"joint {j!r} is not one of the arm's {list(arm.joint_names)}")
        why = check(x)
        if why:
            c.fail(k, v, f"{j}: {why}")
    return dict(v)


def _hardware_table(src, table, arm) -> dict:
    """The checked ``[hardware]`` table (docs/hardware.md) as plain settings."""
    from passivearm.hardware.ak import ak_model

    c = _Checker(src, "hardware", table, _HARDWARE)
    out: dict[str, Any] = {}
    if c.has("can"):
        out["channel"] = c.string("can")
    if c.has("interface"):
        out["interface"] = c.string("interface", choices=("socketcan", "virtual",
                                                          "udp_multicast"))
    for k in ("period", "duration", "timeout", "saturation_time", "start_timeout"):
        if c.has(k):
            out[k] = c.number(k, positive=True)
    if c.has("read_budget"):
        out["read_budget"] = c.number("read_budget", positive=True)
        if not out["read_budget"] < 1:
            c.fail("read_budget", out["read_budget"], "must be a fraction of the period < 1")

    def spec(x):
        if not isinstance(x, str) or ":" not in x:
            return "must read 'ID:MODEL', e.g. '1:AK80-6-V2'"
        ident, model = x.split(":", 1)
        if not ident.strip().isdigit() or not 1 <= int(ident) <= 127:
            return f"CAN id {ident!r} must be an integer in 1..127"
        try:
            ak_model(model.strip())
        except ConfigError as e:
            return str(e)
        return None

    out["motors"] = [f"{j}={x}" for j, x in _joint_map(c, "motor", arm, spec).items()]
    out["encoders"] = [f"{j}={x}" for j, x in _joint_map(c, "encoder", arm, spec).items()]
    out["directions"] = _joint_map(c, "direction", arm, lambda x: None if (
        isinstance(x, int) and not isinstance(x, bool) and x in (1, -1)) else "must be 1 or -1")
    out["offsets"] = {j: float(x) for j, x in _joint_map(c, "offset", arm, lambda x: None if (
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x))
        else "must be a finite angle in rad").items()}

    def pair(x):
        ok = (isinstance(x, list) and len(x) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            for v in x) and x[0] < x[1])
        return None if ok else "must be [lo, hi] in rad with lo < hi"

    rng = _joint_map(c, "range", arm, pair)
    if rng:
        out["ranges"] = {j: (float(a), float(b)) for j, (a, b) in rng.items()}
    if c.has("velocity_limit"):
        v = c.get("velocity_limit")
        if isinstance(v, dict):
            out["velocity_limit"] = {j: float(x) for j, x in _joint_map(
                c, "velocity_limit", arm, lambda x: None if (
                    isinstance(x, (int, float)) and not isinstance(x, bool) and _pos(x))
                else "must be > 0 rad/s").items()}
        else:
            out["velocity_limit"] = c.number("velocity_limit", positive=True)
    if c.has("torque_limit"):
        out["torque_limit"] = tuple(c.vector("torque_limit", positive=True))
    if c.has("overrun"):
        out["overrun"] = c.string("overrun", choices=("catch_up", "skip"))
    if c.has("zero"):
        z = c.names("zero")
        for j in z:
            if j not in arm.joint_names:
                c.fail("zero", table["zero"], f"joint {j!r} is not one of the arm's "
                       f"{list(arm.joint_names)}")
        out["zero"] = tuple(z)
    return out


def _pos(x) -> bool:
    return math.isfinite(x) and x > 0


def hardware_config(table: dict, *, source: str = "<scenario>", arm=None, channel=None,
                    interface=None, motors=None, encoders=None, period=None):
    """A :class:`passivearm.hardware.HardwareConfig` from checked ``[hardware]`` settings
    (:func:`parse_scenario` checks the table) and the CLI's overrides (None: the table's)."""
    from passivearm.hardware.rig import HardwareConfig

    t = dict(table)
    t.pop("duration", None)
    kw = {k: t.pop(k) for k in ("directions", "offsets") if k in t}
    ms = list(motors) if motors else t.pop("motors", [])
    es = list(encoders) if encoders else t.pop("encoders", [])
    t.pop("motors", None)
    t.pop("encoders", None)
    ch = channel if channel is not None else t.pop("channel", None)
    t.pop("channel", None)
    if ch is None:
        raise ConfigError(f"{source}: no CAN channel: give --can CHANNEL or hardware.can")
    if interface is not None:
        t["interface"] = interface
    if period is not None:
        t["period"] = period
    if not ms and not es:
        raise ConfigError(f"{source}: no motors: give --motor JOINT=ID:MODEL (and --encoder "
                          "for passive joints) or a [hardware] motor table")
    return HardwareConfig.from_specs(ch, motors=ms, encoders=es, **kw, **t)


def build_arm(src, table, base_dir="."):
    """The arm of an ``[arm]`` table (docs/scenario.md); ConfigError naming the bad key."""
    c = _Checker(src, "arm", table, _ARM)
    if c.has("file"):
        extra = [k for k in table if k != "file"]
        if extra:
            c.fail(extra[0], table[extra[0]], "arm.file takes no other [arm] keys (the file "
                   "holds the whole arm)")
        path = Path(c.string("file"))
        path = path if path.is_absolute() else Path(base_dir) / path
        return c.wrap("file", lambda: load_arm(path))
    model = c.string("model", "paper", choices=("paper", "planar"))
    if model == "paper":
        extra = [k for k in table if k not in ("model",) + _PAPER_ONLY_OVERRIDES]
        if extra:
            c.fail(extra[0], table[extra[0]], "the built-in 'paper' arm takes only "
                   f"{', '.join(_PAPER_ONLY_OVERRIDES)}; use model = 'planar' for your own")
        n = 2
    else:
        n = len(c.vector("masses", required=True, positive=True, scalar_ok=False))
    kw = {}
    for k, opts in (("viscous", {"nonneg": True}), ("coulomb", {"nonneg": True}),
                    ("coulomb_velocity", {"nonneg": True})):
        v = c.vector(k, length=n, **opts)
        if v is not None:
            kw[k] = v
    tl = _vector_or_inf(c, "torque_limit", positive=True)
    if tl is not None and any(not x > 0 for x in tl):
        c.fail("torque_limit", table["torque_limit"], "entries must be > 0")
    if tl is not None:
        kw["torque_limit"] = tl
    for k in ("passive", "brakes"):
        v = c.names(k)
        if v is not None:
            kw[k] = v
    if model == "paper":
        from passivearm.model.planar import PAPER_JOINTS

        key = next((k for k in ("passive", "brakes") if k in kw and any(
            j not in PAPER_JOINTS and not (isinstance(j, int) and 0 <= j < 2)
            for j in kw[k])), "torque_limit" if "torque_limit" in kw else None)
        return c.wrap(key, lambda: paper_arm(**kw))
    kw["masses"] = c.vector("masses", required=True, positive=True, scalar_ok=False)
    kw["lengths"] = c.vector("lengths", required=True, length=n, positive=True)
    for k, opts in (("com", {"nonneg": True}), ("inertia", {"nonneg": True}),
                    ("rotor_inertia", {"nonneg": True})):
        v = c.vector(k, length=n, **opts)
        if v is not None:
            kw[k] = v
    g = c.vector("gravity", length=2, scalar_ok=False)
    if g is not None:
        if len(g) != 2:
            c.fail("gravity", table["gravity"], "must be [gx, gy] in m/s^2")
        kw["gravity"] = g
    names = c.names("joint_names")
    if names is not None:
        if any(not isinstance(x, str) for x in names):
            c.fail("joint_names", table["joint_names"], "must be a list of strings")
        kw["joint_names"] = names
    if "passive" not in kw:
        c.fail("passive", None, "is required for a planar arm (the passive joints)")
    masses, lengths = kw.pop("masses"), kw.pop("lengths")
    return c.wrap("passive", lambda: PlanarArm(masses, lengths, name="scenario", **kw))


def _initial(src, table, arm):
    c = _Checker(src, "initial", table, _INITIAL)
    if c.has("tip") == c.has("q"):
        c.fail("tip" if c.has("tip") else "q", table.get("tip", table.get("q")),
               "give exactly one of initial.tip = [x, y] (m) or initial.q (rad)")
    if c.has("tip"):
        tip = c.vector("tip", scalar_ok=False)
        if len(tip) != 2:
            c.fail("tip", table["tip"], "must be [x, y] in m")
        branch = c.integer("branch", 1, choices=(1, -1))
        if not hasattr(arm, "inverse_kinematics") or arm.n != 2:
            c.fail("tip", table["tip"], "needs a 2-link arm; give initial.q instead")
        q0 = c.wrap("tip", lambda: arm.inverse_kinematics(tip[0], tip[1], branch=branch))
    else:
        if c.has("branch"):
            c.fail("branch", table["branch"], "only applies with initial.tip")
        q0 = np.array(c.vector("q", scalar_ok=False))
        if q0.size != arm.n:
            c.fail("q", table["q"], f"must have {arm.n} joint angles (rad)")
    qd0 = np.array(c.vector("qd", [0.0] * arm.n, scalar_ok=False))
    if qd0.size != arm.n:
        c.fail("qd", table["qd"], f"must have {arm.n} joint velocities (rad/s)")
    locked = c.names("locked", [])
    for j in locked:
        c.wrap("locked", lambda j=j: arm.joint_index(j))
        if arm.joint_index(j) not in arm.actuation.brakes:
            c.fail("locked", table["locked"], f"joint {j!r} has no brake (arm.brakes)")
    return np.asarray(q0, float), qd0, locked


def _reference(src, table, y0, base_dir):
    c = _Checker(src, "reference", table, _REFERENCE)
    kind = c.string("type", required=True, choices=_REF_TYPES)
    r = y0.size
    allowed = {"step": {"type", "target", "t0"},
               "ramp": {"type", "start", "speed", "rise_time", "t0"},
               "trapezoid": {"type", "start", "target", "vmax", "amax", "t0"},
               "constant_velocity": {"type", "start", "velocity", "t0"},
               "csv": {"type", "file"}}[kind]
    extra = [k for k in table if k not in allowed]
    if extra:
        c.fail(extra[0], table[extra[0]], f"is not used by reference type {kind!r} (which "
               f"takes {', '.join(sorted(allowed - {'type'}))})")
    t0 = c.number("t0", 0.0, nonneg=True)

    def vec(k, default=None) -> np.ndarray:
        """The vector ``k`` (r,): required unless it has a default."""
        v = c.vector(k, default, length=r, required=default is None)
        return np.broadcast_to(np.array(v), (r,)).copy()

    start = vec("start", default=y0.tolist())
    if kind == "step":
        return kind, Step(vec("target"), initial=y0, t0=t0)
    if kind == "ramp":
        return kind, Ramp(start, vec("speed"), c.number("rise_time", required=True,
                                                         positive=True), t0=t0)
    if kind == "trapezoid":
        return kind, Trapezoid(start, vec("target"), c.number("vmax", required=True,
                                                              positive=True),
                               c.number("amax", required=True, positive=True), t0=t0)
    if kind == "constant_velocity":
        return kind, ConstantVelocity(start, vec("velocity"), t0=t0)
    path = Path(c.string("file", required=True))
    path = path if path.is_absolute() else Path(base_dir) / path
    if not path.exists():
        c.fail("file", table["file"], f"no such file {path}")
    samples = c.wrap("file", lambda: Samples.from_csv(path))
    if samples.values.shape[1] != r:
        c.fail("file", table["file"], f"has {samples.values.shape[1]} value columns; "
               f"{r} controlled coordinate(s) need {r}")
    return kind, samples


def _controller(src, table, arm):
    c = _Checker(src, "control", table, _CONTROL)
    controlled = c.names("controlled")
    if controlled is None:
        c.fail("controlled", None, "is required (e.g. controlled = ['y'])")
    if any(not isinstance(x, str) for x in controlled):
        c.fail("controlled", table["controlled"], "must be coordinate names such as 'y'")
    r = arm.actuation.r
    c.wrap("controlled", lambda: arm.coordinates(controlled))
    if len(controlled) != r:
        c.fail("controlled", table["controlled"],
               f"the arm has {r} motor(s): choose exactly {r} controlled coordinate(s)")
    explicit = [k for k in ("kp", "kv", "ki") if c.has(k)]
    if explicit and c.has("omega"):
        c.fail("omega", table["omega"], "give either omega or kp/kv/ki, not both")
    limit = c.number("integral_limit", math.inf, positive=True)
    if explicit:
        missing = [k for k in ("kp", "kv") if not c.has(k)]
        if missing:
            c.fail(missing[0], None, "is required with explicit gains (kp, kv; ki optional)")
        if c.has("integral"):
            c.fail("integral", table["integral"], "only applies with omega")
        g = [np.broadcast_to(np.array(c.vector(k, [0.0], length=r, nonneg=True)), (r,))
             for k in ("kp", "kv", "ki")]
        gains = c.wrap("kp", lambda: PIDGains(g[0], g[1], g[2], integral_limit=limit))
    else:
        omega = c.number("omega", 10.0, positive=True)
        integral = c.boolean("integral", True)
        gains = c.wrap("omega", lambda: PIDGains.critically_damped(
            omega, r, integral=integral, integral_limit=limit))
    if c.number("threshold", 1e-3) >= 1.0:
        c.fail("threshold", table["threshold"], "must be < 1 (the measure is in [-1, 1])")
    policy = c.wrap("policy", lambda: SingularityPolicy(
        mode=c.string("policy", "raise", choices=("raise", "damped", "saturate")),
        threshold=c.number("threshold", 1e-3, nonneg=True),
        damping=c.number("damping", 0.05, nonneg=True)))
    return controlled, gains, policy, c.boolean("feedforward", True)


def parse_scenario(config: dict, *, source: str = "<scenario>", base_dir=".",
                   default_name: str = "scenario") -> Scenario:
    """Check a scenario's content (the dict of a TOML file) and build it.

    Raises :class:`ConfigError` naming the first bad key and its value (module doc).
    """
    top = _Checker(source, "", config, _TOP)
    name = top.name("name", default_name)
    if not name or any(ch in name for ch in "/\\") or name.startswith("."):
        top.fail("name", name, "must be a plain file stem such as 'step_y'")
    if not name.isprintable():  # a NUL or a newline: no file can be named by it
        bad = next(ch for ch in name if not ch.isprintable())
        top.fail("name", name, f"holds the control character {bad!r}; give a plain file stem "
                 "such as 'step_y'")
    top.string("description", "")
    for sect in ("control", "reference"):
        if sect not in config:
            raise ConfigError(f"{source}: table [{sect}] is required")
    arm = build_arm(source, config.get("arm", {}), base_dir)
    q0, qd0, locked = _initial(source, config.get("initial", {"tip": [0.4, 0.0]}), arm)
    controlled, gains, policy, ff = _controller(source, config["control"], arm)
    # orientation components (<frame>.rx|ry|rz) continuous about the start posture
    coords = (arm.coordinates(controlled, about=q0) if hasattr(arm, "frame_motion")
              else controlled)
    y0 = (arm.coordinates(coords) if coords is controlled else coords).value(q0)
    kind, ref = _reference(source, config["reference"], y0, base_dir)
    controller = CouplingController(arm, coords, reference=ref, gains=gains,
                                    policy=policy, feedforward=ff)
    sim = _Checker(source, "simulation", config.get("simulation", {}), _SIMULATION)
    duration = sim.number("duration", required=True, positive=True)
    dt = sim.number("dt", 1e-3, positive=True)
    if dt > duration:
        sim.fail("dt", dt, f"the control period must not exceed duration = {duration} s")
    sim.wrap("dt", lambda: control_timing(dt))
    if sim.has("substeps") and sim.has("integrator_dt"):
        sim.fail("integrator_dt", sim.get("integrator_dt"), "give substeps or integrator_dt")
    substeps = sim.integer("substeps", 1, minimum=1)
    if sim.has("integrator_dt"):
        h = sim.number("integrator_dt", positive=True)
        k = dt / h
        if not math.isfinite(k) or abs(k - round(k)) > 1e-9 or round(k) < 1:
            sim.fail("integrator_dt", h, f"must divide simulation.dt = {dt} s a whole number "
                     "of times")
        substeps = int(round(k))
    sim.wrap("integrator_dt" if sim.has("integrator_dt") else "substeps",
             lambda: control_timing(dt, substeps))
    steps = sim.wrap("duration", lambda: control_steps(duration, dt))
    sim.wrap("duration", lambda: record_plan(
        steps, 1, 8 * (2 * arm.n + 3 * arm.actuation.r + 4) + arm.n, MEMORY_BUDGET,
        advice="shorten simulation.duration or lengthen simulation.dt"))
    default_log = ["x", "y"] if arm.n == 2 else list(controlled)
    log = sim.names("log", default_log)
    sim.wrap("log", lambda: arm.coordinates(log))
    events = []
    sched = config.get("brake_schedule", [])
    if not isinstance(sched, list):
        top.fail("brake_schedule", sched, "must be an array of tables [[brake_schedule]]")
    for i, ev in enumerate(sched):
        b = _Checker(source, f"brake_schedule[{i}]", ev, _BRAKE)
        t = b.number("t", required=True, nonneg=True)
        joint = b.get("joint")
        if joint is None:
            b.fail("joint", None, "is required")
        b.wrap("joint", lambda joint=joint: arm.joint_index(joint))
        if arm.joint_index(joint) not in arm.actuation.brakes:
            b.fail("joint", joint, "this joint has no brake (see arm.brakes)")
        lk = b.boolean("locked")
        if lk is None:
            b.fail("locked", None, "is required (true to lock, false to release)")
        events.append(BrakeEvent(t, joint, lk))
    seed = top.integer("seed", None, minimum=0)
    effects = _effects(source, config, arm, dt)
    if effects is not None:  # the signals and the noise drawn for every period (run_loop)
        n, r = arm.n, arm.actuation.r
        sim.wrap("duration", lambda: record_plan(
            steps, 1, 8 * (4 * n + 4 * r + 4) + 2 * n, MEMORY_BUDGET,
            bytes_per_step=8 * (2 * n + r + 1),
            advice="shorten simulation.duration or lengthen simulation.dt"))
    plant = arm
    if "model_error" in config:
        plant = _model_error(source, config["model_error"], arm, seed)
    if effects is not None and effects.random and seed is None:
        top.fail("seed", None, "is required: the effects draw noise or jitter (seed = 1)")
    hw = _hardware_table(source, config["hardware"], arm) if "hardware" in config else None
    return Scenario(name=name, arm=arm, controller=controller, q0=q0, qd0=qd0,
                    duration=duration, dt_control=dt, substeps=substeps, locked=locked,
                    brake_schedule=events, log=list(log), reference_type=kind,
                    config=config, plant=plant, effects=effects, seed=seed, hardware=hw)


def load_scenario(path) -> Scenario:
    """Read and check a scenario TOML file (module doc); :class:`ConfigError` if invalid,
    or if it is not a regular file of at most ``passivearm._files.LIMITS["scenario"]``
    bytes nested at most ``MAX_DEPTH`` deep (a device or a FIFO is refused without a read)."""
    from passivearm._files import read_text

    text = read_text(path, "scenario file", "scenario")
    path = Path(path)
    config = loads_toml(text, path.name)
    return parse_scenario(config, source=path.name, base_dir=path.parent,
                          default_name=path.stem)


