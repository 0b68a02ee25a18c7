"""What a robustness sweep runs, as data: controllers (tasks), perturbations, success criteria.

A sweep is the product controllers x perturbations x sizes x samples. Sample k of a
(controller, perturbation, size) cell is one rollout: the controller's task from a start
drawn in a small disc around its nominal start (sample 0 is the nominal start), under
:class:`Effects` that the perturbation's adapter makes from the size and the rollout's own
random generator (docs/robustness.md):

    effects_k = perturbation.effects(size, rng_k)        rng_k = Generator(SeedSequence(
                                                           seed, spawn_key=(cell id, k)))

so every number depends on the seed and the rollout's identity only, never on how rollouts
are grouped into chunks or which worker ran them.

Success criteria (:class:`Criteria`):

* coupling (``coupling_y``, ``coupling_x``, ``joint_space``, ``switching``): at the last
  sample the controlled coordinate, measured on the plant, is within ``tol`` (0.1 mm; 1e-4
  rad for a joint angle) of its target; the applied torque stayed strictly below the motor's
  limit (never saturated); no dynamic-singularity stop and no divergence.
* point-to-point (``ptp``): at the end the tip is within ``tol`` of the goal, every joint
  slower than ``rest_speed``, the commanded torque never above the limit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from passivearm.errors import ConfigError, UnknownNameError

#: the paper's arm with this motor torque limit (N m) is the arm of every sweep
TORQUE_LIMIT = 30.0
#: default rollouts per chunk: compiled batched rollouts take about 5 ms each (1.5 s at
#: 1 kHz), readable ones 1-3 s (a task should be about a second or more of work)
COMPILED_CHUNK = 128
READABLE_CHUNK = 1


@dataclass(frozen=True)
class Criteria:
    """Stated success criteria (module doc). tol m (or rad), rest_speed rad/s."""

    tol: float = 1e-4
    rest_speed: float = 1e-3


@dataclass(frozen=True)
class ControllerSpec:
    """A controller and its task on the paper's arm.

    kind : ``"coupling"`` (CouplingController with a Step), ``"switching"``
    (SwitchingController tracking a constant-velocity y reference through y's singular set),
    ``"ptp"`` (brake point-to-point, PTPController). controlled : the coordinate checked.
    start : nominal start tip (x, y) m, branch of the inverse kinematics; target : the step
    target (m or rad) or the ptp goal (x, y) m; velocity : switching reference speed, m/s.
    duration : s (ptp: the longest run, s). jitter : radius of the start disc, m.
    samples : rollouts per (perturbation, size) in a full and a quick sweep.
    compiled : the controller runs in the compiled batched rollout (the coupling law with a
    step); otherwise in the readable simulator (Python controllers).
    stride : the full sweep runs every stride-th size of each perturbation (the expensive
    readable-only controllers use 2).
    """

    name: str
    kind: str
    controlled: str
    start: tuple
    branch: int
    target: tuple
    duration: float
    description: str
    jitter: float = 0.01
    velocity: float = 0.0
    samples: int = 128
    samples_quick: int = 16
    compiled: bool = True
    stride: int = 1

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(self).items()}


CONTROLLERS: dict[str, ControllerSpec] = {c.name: c for c in (
    ControllerSpec("coupling_y", "coupling", "y", (0.4, 0.0), 1, (0.05,), 1.5,
                   "coupling law, y controlled (Fig. 4a step to y = 0.05 m), x compensating"),
    ControllerSpec("coupling_x", "coupling", "x", (0.4, 0.0), 1, (0.42,), 1.5,
                   "coupling law, x controlled (step to x = 0.42 m), y compensating"),
    ControllerSpec("joint_space", "coupling", "psi", (0.4, 0.0), 1, (1.55,), 1.5,
                   "joint-space coupling baseline (controlled = the passive joint psi, step "
                   "to 1.55 rad)"),
    ControllerSpec("switching", "switching", "y", (0.3, 0.2), -1, (), 3.5,
                   "switching supervisor ((y), (x)): y tracks y0 + 0.05 t through y's "
                   "singular set, x controlled while |mu_y| is low", velocity=0.05,
                   samples=1, samples_quick=1, compiled=False, stride=2),
    ControllerSpec("ptp", "ptp", "tip", (0.4, 0.0), 1, (0.25, 0.3), 8.0,
                   "brake point-to-point (plan_ptp + PTPController) from (0.4, 0) m to "
                   "(0.25, 0.3) m, at rest", samples=1, samples_quick=1, compiled=False,
                   stride=2),
)}


@dataclass(frozen=True)
class Effects:
    """Per-rollout inputs a perturbation sets (each off by default).

    model : {parameter: relative error} of the plant against the controller's model
        (plant value = model value (1 + e), every link). q_offset : (n,) added to the start
        posture, rad. position_noise : std of the sensed joint angles, rad. resolution :
        encoder quantum, rad per count. torque_noise : std of additive torque noise, N m,
        drawn per control period. torque_lag : time constant of the first-order lag of the
        motor torque, s. delay : computation delay, control periods. brake_delay : brake
        engagement and release delay, control periods. holding_torque : the largest torque
        the engaged brake holds, N m (inf: the ideal brake); above it the joint slips
        against the same (kinetic) torque.

    :meth:`hardware` turns them into the hardware effects of the simulators
    (:class:`passivearm.sim.effects.Effects`); the model error and the offset are applied
    to the plant and to the start posture.
    """

    model: tuple = ()
    q_offset: tuple = ()
    position_noise: float = 0.0
    resolution: float = 0.0
    torque_noise: float = 0.0
    torque_lag: float = 0.0
    delay: int = 0
    brake_delay: int = 0
    holding_torque: float = math.inf

    @property
    def brakes(self) -> bool:
        """True if a brake effect is set (a delay or a finite holding torque)."""
        return bool(self.brake_delay) or math.isfinite(self.holding_torque)

    def hardware(self, dt_control: float):
        """The :class:`passivearm.sim.effects.Effects` of these inputs (docs/method.md
        section 12): Sensor(noise, resolution), Actuator(noise_std, lag), Brake(engage_delay
        = release_delay = brake_delay dt, holding_torque) and the computation delay; None
        when none is set (the plain simulator)."""
        from passivearm.sim import effects as fx

        sensor = (fx.Sensor(noise=self.position_noise, resolution=self.resolution)
                  if (self.position_noise or self.resolution) else None)
        actuator = (fx.Actuator(noise_std=self.torque_noise, lag=self.torque_lag)
                    if (self.torque_noise or self.torque_lag) else None)
        brake = (fx.Brake(engage_delay=self.brake_delay * dt_control,
                          release_delay=self.brake_delay * dt_control,
                          holding_torque=self.holding_torque) if self.brakes else None)
        if sensor is None and actuator is None and brake is None and not self.delay:
            return None
        return fx.Effects(sensor=sensor, actuator=actuator, brake=brake, delay=self.delay)


#: PlanarArm arguments a model error may perturb (the column of arm.params)
MODEL_PARAMETERS = ("masses", "lengths", "com", "inertia", "rotor_inertia", "viscous")


def _model(param):
    return lambda s, rng, n: Effects(model=((param, float(s)),))


def _offset(s, rng, n):
    d = rng.standard_normal(n)
    return Effects(q_offset=tuple(float(v) for v in s * d / np.linalg.norm(d)))


@dataclass(frozen=True)
class Perturbation:
    """A perturbation: a name, the unit of its size, the sizes of a full and of a quick sweep,
    the controllers it applies to (None: all) and its adapter ``effects(size, rng, n) ->
    Effects``."""

    name: str
    unit: str
    sizes: tuple
    sizes_quick: tuple
    effects: Callable[[float, np.random.Generator, int], Effects] = field(compare=False)
    description: str = ""
    only: tuple | None = None
    integer: bool = False

    def applies(self, controller: str) -> bool:
        return self.only is None or controller in self.only


PERTURBATIONS: dict[str, Perturbation] = {p.name: p for p in (
    *(Perturbation(f"model_error.{m}", "relative", (-0.5, -0.2, 0.2, 0.5), (0.2,), _model(m),
                   f"plant {m} = model {m} (1 + size), every link")
      for m in MODEL_PARAMETERS),
    Perturbation("position_noise", "rad", (1e-5, 1e-4, 1e-3), (1e-4,),
                 lambda s, rng, n: Effects(position_noise=float(s)),
                 "Gaussian noise on the sensed joint angles (std)"),
    Perturbation("encoder_resolution", "rad", (2 * math.pi / 2**16, 2 * math.pi / 2**12,
                                               2 * math.pi / 2**9), (2 * math.pi / 2**12,),
                 lambda s, rng, n: Effects(resolution=float(s)),
                 "encoder quantum (2 pi / counts per turn)"),
    Perturbation("torque_noise", "N m", (0.01, 0.1, 1.0), (0.1,),
                 lambda s, rng, n: Effects(torque_noise=float(s)),
                 "Gaussian noise added to the motor torque each period (std)"),
    Perturbation("torque_lag", "s", (0.002, 0.01, 0.05), (0.01,),
                 lambda s, rng, n: Effects(torque_lag=float(s)),
                 "first-order lag of the applied torque (time constant)"),
    Perturbation("computation_delay", "periods", (1, 2, 5), (1,),
                 lambda s, rng, n: Effects(delay=int(s)),
                 "torque applied k control periods late", integer=True),
    Perturbation("brake_delay", "periods", (5, 20, 50), (20,),
                 lambda s, rng, n: Effects(brake_delay=int(s)),
                 "brake engages / releases k control periods after the command",
                 only=("ptp",), integer=True),
    Perturbation("brake_holding", "N m", (0.5, 0.2, 0.1, 0.05, 0.02), (0.1,),
                 lambda s, rng, n: Effects(holding_torque=float(s)),
                 "the engaged brake holds at most this torque and slips (against it) above "
                 "(the nominal task loads the brake up to 0.12 N m)", only=("ptp",)),
    Perturbation("initial_offset", "rad", (0.01, 0.05, 0.2), (0.05,), _offset,
                 "start posture offset by size in a random joint-space direction"),
)}

def resolve_controllers(names) -> tuple[str, ...]:
    """Controller names checked (None: all). UnknownNameError names the valid ones."""
    if names is None:
        return tuple(CONTROLLERS)
    out = []
    for n in names:
        if n not in CONTROLLERS:
            raise UnknownNameError(f"unknown controller {n!r}; choose from "
                                   f"{', '.join(CONTROLLERS)}")
        out.append(n)
    if not out:
        raise ConfigError("no controller given; name at least one of " + ", ".join(CONTROLLERS))
    return tuple(dict.fromkeys(out))


def resolve_perturbations(names) -> tuple[str, ...]:
    """Perturbation names checked (None: all; ``model_error`` stands for every
    ``model_error.*``)."""
    if names is None:
        return tuple(PERTURBATIONS)
    out = []
    for n in names:
        if n == "model_error":
            out += [p for p in PERTURBATIONS if p.startswith("model_error.")]
        elif n in PERTURBATIONS:
            out.append(n)
        else:
            raise UnknownNameError(f"unknown perturbation {n!r}; choose from model_error, "
                                   f"{', '.join(PERTURBATIONS)}")
    if not out:
        raise ConfigError("no perturbation given; name at least one of model_error, "
                          + ", ".join(PERTURBATIONS))
    return tuple(dict.fromkeys(out))


def check_sizes(name: str, sizes) -> tuple:
    """Sizes of a perturbation as a tuple of floats (ints for integer ones); ConfigError if
    empty, non-finite or (for a delay) not a whole number >= 0."""
    p = PERTURBATIONS[name]
    s = tuple(sizes)
    if not s:
        raise ConfigError(f"the range of {name} is empty; give at least one size")
    out = []
    for v in s:
        v = float(v)
        if not math.isfinite(v):
            raise ConfigError(f"size {v} of {name} is not finite")
        if p.integer:
            if v != int(v) or v < 0:
                raise ConfigError(f"{name} sizes are whole numbers of control periods >= 0, "
                                  f"got {v}")
            v = int(v)
        elif name != "initial_offset" and not name.startswith("model_error.") and v < 0:
            raise ConfigError(f"{name} sizes must be >= 0, got {v}")
        elif name.startswith("model_error.") and v <= -1:
            raise ConfigError(f"a model error of {v} makes the plant {name[12:]} <= 0; "
                              "give sizes > -1")
        out.append(v)
    return tuple(out)


@dataclass(frozen=True)
class SweepSpec:
    """A whole sweep: controllers, perturbations with their sizes, samples, seed, criteria.

    sizes : {perturbation: sizes} overrides; samples : overrides every controller's count;
    quick : the quick sizes and sample counts; workspace : goals per side of the ptp
    workspace map grid (0: no map); chunk_size : rollouts per chunk (None: per controller,
    :meth:`chunk_of`: :data:`COMPILED_CHUNK` for the compiled ones, :data:`READABLE_CHUNK`
    for the others, so that a task is about a second of work).
    """

    controllers: tuple
    perturbations: tuple
    seed: int = 0
    quick: bool = False
    sizes: tuple = ()
    samples: int | None = None
    workspace: int = 5
    criteria: Criteria = Criteria()
    chunk_size: int | None = None

    @classmethod
    def build(cls, controllers=None, perturbations=None, *, seed: int = 0,
              quick: bool = False, sizes: dict | None = None, samples: int | None = None,
              workspace: int | None = None, chunk_size: int | None = None) -> SweepSpec:
        """A checked spec (names resolved, ranges checked; errors name what to do)."""
        c = resolve_controllers(controllers)
        p = resolve_perturbations(perturbations)
        sz = []
        for name, vals in (sizes or {}).items():
            if name not in PERTURBATIONS:
                resolve_perturbations([name])
            sz.append((name, check_sizes(name, vals)))
        if samples is not None and (int(samples) != samples or samples < 1):
            raise ConfigError(f"samples must be a whole number >= 1, got {samples}")
        if chunk_size is not None and (int(chunk_size) != chunk_size or chunk_size < 1):
            raise ConfigError(f"chunk_size must be a whole number >= 1, got {chunk_size}")
        ws = (1 if quick else 4) if workspace is None else int(workspace)
        if ws < 0:
            raise ConfigError(f"workspace grid must be >= 0 goals per side, got {workspace}")
        if not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"seed must be a whole number >= 0, got {seed!r}")
        return cls(c, p, int(seed), bool(quick), tuple(sz), samples, ws, Criteria(),
                   None if chunk_size is None else int(chunk_size))

    def sizes_of(self, name: str, controller: str | None = None) -> tuple:
        """Sizes of perturbation ``name`` (for ``controller``: its stride applies to the
        default sizes of a full sweep)."""
        over = dict(self.sizes)
        if name in over:
            return over[name]
        p = PERTURBATIONS[name]
        if self.quick:
            return p.sizes_quick
        stride = CONTROLLERS[controller].stride if controller else 1
        return p.sizes[::stride]

    def samples_of(self, controller: str) -> int:
        if self.samples is not None:
            return self.samples
        c = CONTROLLERS[controller]
        return c.samples_quick if self.quick else c.samples

    def chunk_of(self, controller: str) -> int:
        """Rollouts per chunk of ``controller``."""
        if self.chunk_size is not None:
            return self.chunk_size
        return COMPILED_CHUNK if CONTROLLERS[controller].compiled else READABLE_CHUNK

    def with_(self, **kw) -> SweepSpec:
        return replace(self, **kw)


def workspace_goals(k: int, *, reach: float = 0.6) -> np.ndarray:
    """Goals (m, (G, 2)) of the point-to-point workspace map: a k x k grid over the upper
    half of the workspace disc (x in [-0.5, 0.5], y in [0.05, 0.5]), kept where
    0.1 m <= |goal| <= reach - 0.05 m."""
    if k <= 0:
        return np.zeros((0, 2))
    xs = np.linspace(-0.5, 0.5, k) if k > 1 else np.array([0.2])
    ys = np.linspace(0.05, 0.5, k) if k > 1 else np.array([0.3])
    g = np.array([(x, y) for y in ys for x in xs])
    r = np.hypot(g[:, 0], g[:, 1])
    return g[(r >= 0.1) & (r <= reach - 0.05)]


__all__ = ["COMPILED_CHUNK", "CONTROLLERS", "MODEL_PARAMETERS", "PERTURBATIONS",
           "READABLE_CHUNK", "TORQUE_LIMIT",
           "ControllerSpec", "Criteria", "Effects", "Perturbation", "SweepSpec",
           "check_sizes", "resolve_controllers", "resolve_perturbations", "workspace_goals"]
