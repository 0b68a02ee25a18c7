"""Model error: an arm whose parameters differ from another's by stated factors or seeded
random factors (docs/method.md section 12).

    p_plant = f p_model,   f a number, or drawn: Uniform(low, high), Normal(mean, std)

``perturb(arm, spec, rng=rng)`` returns a new arm (same joints, actuation and names); the
controller keeps the original, so ``simulate(perturb(arm, spec, rng=rng), controller)`` runs
a controller on a wrong model. ``spec`` maps parameter names to factors::

    {"masses": 1.2}                 every link's mass times 1.2
    {"lengths[1]": 0.9}             link 1 (0-based) only
    {"inertia.psi": Uniform(0.7, 1.3)}   the link of joint psi, a seeded uniform factor
    {"com": [1.1, 0.95]}            one factor per joint

Planar arms: :data:`PLANAR_PARAMETERS`. URDF arms: ``mass``, ``com`` (the centre-of-mass
offset), ``inertia`` (the rotational inertia about the centre of mass) of each joint's child
link, and ``armature``, ``damping``, ``friction`` per joint (:data:`URDF_PARAMETERS`).

A perturbed URDF arm carries its error into its MuJoCo plant (``to_mujoco()``, hence
``simulate_mujoco``): armature, damping and friction through the arm's arrays, and the
links' mass, centre and inertia by :class:`MujocoModelError`, which writes into the imported
MjModel the same composite body Pinocchio holds for each joint (its child link and the links
fixed to it, about their common centre, in the joint frame):

    m' = f_mass m,   c' = f_com c,   I_c' = f_inertia I_c

on the joint's body (the fixed links' bodies keep their frames, with no mass of their own).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from passivearm._optional import require
from passivearm.errors import ConfigError, ModelError, UnknownNameError
from passivearm.model.planar import PARAMETERS, PlanarArm

#: parameter names of a planar arm (the columns of its parameter table)
PLANAR_PARAMETERS = PARAMETERS
#: parameter names of a URDF arm
URDF_PARAMETERS = ("mass", "com", "inertia", "armature", "damping", "friction")


@dataclass(frozen=True)
class Uniform:
    """A factor drawn uniformly from [low, high)."""

    low: float
    high: float

    def __post_init__(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.high > self.low):
            raise ConfigError(f"Uniform({self.low}, {self.high}): need finite low < high")

    def draw(self, rng, size):
        return rng.uniform(self.low, self.high, size)


@dataclass(frozen=True)
class Normal:
    """A factor drawn from N(mean, std^2)."""

    mean: float = 1.0
    std: float = 0.1

    def __post_init__(self):
        if not (math.isfinite(self.mean) and math.isfinite(self.std) and self.std >= 0):
            raise ConfigError(f"Normal({self.mean}, {self.std}): need a finite mean and std >= 0")

    def draw(self, rng, size):
        return rng.normal(self.mean, self.std, size)


_KEY = re.compile(r"^([a-z_]+)(?:\[(\d+)\]|\.(.+))?$")


def _parse_key(arm, key: str, names: tuple[str, ...]):
    m = _KEY.match(key) if isinstance(key, str) else None
    if m is None or m.group(1) not in names:
        raise UnknownNameError(f"unknown parameter {key!r} in the model-error spec; valid: "
                               f"{', '.join(names)} (optionally name[i] or name.joint)")
    name, idx, joint = m.groups()
    if idx is not None:
        if int(idx) >= arm.n:
            raise UnknownNameError(f"parameter {key!r}: index {idx} out of range 0..{arm.n - 1}")
        return name, [int(idx)]
    if joint is not None:
        return name, [arm.joint_index(joint)]
    return name, list(range(arm.n))


def factors(arm, spec: dict, *, rng=None) -> dict[str, np.ndarray]:
    """{parameter name: (n,) factors} of ``spec`` on ``arm`` (1 where not perturbed); random
    factors are drawn from ``rng`` in the order of the spec's keys."""
    names = PLANAR_PARAMETERS if isinstance(arm, PlanarArm) else URDF_PARAMETERS
    if not isinstance(spec, dict):
        raise ConfigError(f"a model-error spec is a dict of parameter -> factor, got "
                          f"{type(spec).__name__}")
    out = {k: np.ones(arm.n) for k in names}
    for key, f in spec.items():
        name, idx = _parse_key(arm, key, names)
        if isinstance(f, (Uniform, Normal)):
            if rng is None:
                raise ConfigError(f"parameter {key!r} has a random factor: pass "
                                  "rng=numpy.random.default_rng(seed)")
            v = f.draw(rng, len(idx))
        else:
            v = np.asarray(f, float).reshape(-1)
            if v.size not in (1, len(idx)) or not np.all(np.isfinite(v)):
                raise ConfigError(f"parameter {key!r}: factor {f!r} must be a finite number or "
                                  f"{len(idx)} of them")
            v = np.broadcast_to(v, (len(idx),))
        if np.any(v < 0):
            raise ConfigError(f"parameter {key!r}: factor {np.asarray(v).tolist()} is negative;"
                              " a factor scales a physical parameter and must be >= 0")
        out[name][idx] *= v
    return out


def perturb(arm, spec: dict, *, rng=None):
    """A copy of ``arm`` with its parameters scaled by ``spec`` (module doc).

    Raises :class:`UnknownNameError` for an unknown parameter, :class:`ConfigError` for a bad
    factor, :class:`ModelError` if the result is not a valid arm (a zero mass or length).
    """
    f = factors(arm, spec, rng=rng)
    if isinstance(arm, PlanarArm):
        return arm.replace(**{k: v * f[k] for k, v in arm.parameters().items()},
                           name=f"{arm.name} (perturbed)")
    if hasattr(arm, "_model") and hasattr(arm, "armature"):
        return _perturb_urdf(arm, f)
    raise ModelError(f"perturb supports planar and URDF arms, not {type(arm).__name__}; build "
                     "the plant from another model file instead")


def _perturb_urdf(arm, f):
    import copy

    import pinocchio as pin

    model = pin.Model(arm._model)
    for j, name in enumerate(arm.joint_names):
        jid = model.getJointId(name)
        I = model.inertias[jid]
        model.inertias[jid] = pin.Inertia(I.mass * f["mass"][j], I.lever * f["com"][j],
                                          I.inertia * f["inertia"][j])
    new = copy.copy(arm)
    new.__init__(model, source=arm.source, joint_names=arm.joint_names,
                 nq_per_joint=[2 if u else 1 for u in arm._unbounded],
                 armature=np.array(arm.armature) * f["armature"],
                 damping=np.array(arm.damping) * f["damping"],
                 friction=np.array(arm.friction) * f["friction"], actuation=arm.actuation)
    new.file_torque_limit = arm.file_torque_limit
    new.joint_kinds = arm.joint_kinds
    new.friction_velocity = np.array(arm.friction_velocity)
    new._text = getattr(arm, "_text", None)
    old = getattr(arm, "_mujoco_error", None)
    new._mujoco_error = MujocoModelError.of(arm.joint_names, f, old)
    return new


@dataclass(frozen=True)
class MujocoModelError:
    """The link factors of a perturbed URDF arm, applied to the MjModel MuJoCo imports from
    its file (module doc): ``mass``, ``com``, ``inertia`` (n,) factors per joint, in
    ``joints`` order (MuJoCo's joint order, which ``to_mujoco`` checks is the URDF's)."""

    joints: tuple[str, ...]
    mass: tuple[float, ...]
    com: tuple[float, ...]
    inertia: tuple[float, ...]

    @classmethod
    def of(cls, joints, f: dict, old: MujocoModelError | None = None) -> MujocoModelError:
        """The factors ``f`` (:func:`factors`), composed with an earlier perturbation's."""
        k = {name: np.asarray(f[name], float) for name in ("mass", "com", "inertia")}
        if old is not None:
            k = {name: v * np.asarray(getattr(old, name)) for name, v in k.items()}
        return cls(tuple(joints), *(tuple(float(x) for x in k[name])
                                    for name in ("mass", "com", "inertia")))

    def __call__(self, m) -> None:
        """Write the perturbed composite bodies into the MjModel ``m`` (in place)."""
        mujoco = require("mujoco", "models", "a perturbed URDF arm on MuJoCo (to_mujoco)")

        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)  # the fixed links' poses relative to their joint's body
        has_joint = np.zeros(m.nbody, bool)
        has_joint[m.jnt_bodyid] = True
        for j, name in enumerate(self.joints):
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ModelError(f"the MuJoCo import has no joint {name!r}; its model error "
                                 "cannot be carried into the MuJoCo plant")
            b = int(m.jnt_bodyid[jid])
            if int(np.sum(m.jnt_bodyid == b)) > 1:
                raise ModelError(f"joint {name!r} shares its MuJoCo body with another joint; "
                                 "its link's model error cannot be carried into the MuJoCo "
                                 "plant: perturb the model file instead")
            group = _fixed_to(m, b, has_joint)
            R, x = d.xmat[b].reshape(3, 3), d.xpos[b]
            mass = float(sum(m.body_mass[i] for i in group))
            if mass <= 0.0:
                continue  # a massless link: nothing to scale
            c = sum(m.body_mass[i] * d.xipos[i] for i in group) / mass
            Iw = np.zeros((3, 3))
            for i in group:
                Ri = d.ximat[i].reshape(3, 3)
                r = d.xipos[i] - c
                Iw += (Ri * m.body_inertia[i]) @ Ri.T + m.body_mass[i] * (
                    (r @ r) * np.eye(3) - np.outer(r, r))
            c_b = R.T @ (c - x) * self.com[j]              # in the joint's (body) frame
            I_b = (R.T @ Iw @ R) * self.inertia[j]
            w, V = np.linalg.eigh(0.5 * (I_b + I_b.T))
            if np.linalg.det(V) < 0:
                V[:, 0] = -V[:, 0]
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(V).reshape(-1))
            for i in group:
                m.body_mass[i] = 0.0
                m.body_inertia[i] = 0.0
            m.body_mass[b] = mass * self.mass[j]
            m.body_ipos[b] = c_b
            m.body_iquat[b] = quat
            m.body_inertia[b] = np.maximum(w, 0.0)
        mujoco.mj_setConst(m, mujoco.MjData(m))


def _fixed_to(m, b: int, has_joint) -> list[int]:
    """Body b and the bodies fixed to it (descendants reached without crossing a joint)."""
    group, stack = [], [b]
    while stack:
        i = stack.pop()
        group.append(i)
        stack += [k for k in range(m.nbody) if k != i and int(m.body_parentid[k]) == i
                  and not has_joint[k]]
    return group


__all__ = ["MujocoModelError", "Normal", "PLANAR_PARAMETERS", "URDF_PARAMETERS", "Uniform",
           "factors", "perturb"]
