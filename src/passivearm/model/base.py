"""The arm interface: a constant description of a serial arm with active and passive joints.

An arm obeys docs/method.md eq (1)::

    M(q) qdd + b(q, qd) = S_a^T tau + S_p^T tau_brake

Every arm (the closed-form planar family, arms loaded from URDF or MJCF) implements
:class:`Arm`. An arm is immutable: it holds parameters only; a state (q, qd, brake states) is
a plain value passed in; any cache is private and never changes a result.

Which joints are active, which are passive, and which passive joints have a brake is explicit
data (:class:`Actuation`), never inferred from torque limits.
"""

from __future__ import annotations

import copy
import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from passivearm.errors import (
    ActuationError,
    InputError,
    ModelError,
    ModelFileError,
    NonFiniteError,
    UnknownNameError,
)


def read_model_source(source, kind: str) -> tuple[str, str, Path | None]:
    """(text, label, path or None) of a model given as a path or as XML text (``kind`` is
    "URDF" or "MJCF" for the messages): a byte-order mark is dropped; :class:`ModelFileError`
    for None, a directory, a missing or unreadable file, bytes that are not UTF-8, or a name
    the file system refuses (NUL, too long)."""
    import os

    if isinstance(source, bytes):
        try:
            source = source.decode("utf-8")
        except UnicodeDecodeError:
            raise ModelFileError(f"the {kind} text is not UTF-8") from None
    if isinstance(source, str) and source.lstrip("\ufeff \t\r\n").startswith("<"):
        return _few_joints(source.lstrip("\ufeff"), f"<{kind} string>"), f"<{kind} string>", None
    if source is None or not isinstance(source, (str, os.PathLike)):
        raise InputError(f"the {kind} source {source!r} must be a file path or XML text")
    if "\0" in os.fspath(source):
        raise ModelFileError(f"{kind} file name {os.fspath(source)!r} contains a NUL character")
    from passivearm._files import read_text

    path = Path(os.fspath(source))
    if not os.path.lexists(path):
        raise ModelFileError(f"{kind} file '{path}' not found")
    text = read_text(path, f"{kind} file", "model", error=ModelFileError)
    return _few_joints(text, str(path)), str(path), path


def _few_joints(text: str, label: str) -> str:
    """``text``, unless it holds more ``<joint`` elements than 8 :data:`MAX_JOINTS` (fixed
    joints included): such a model is refused before an engine spends its time building it
    (the arm's own check, :class:`Actuation`, counts the moving joints)."""
    count = text.count("<joint")
    if count > 8 * MAX_JOINTS:
        raise ModelFileError(f"{label} has {count} <joint> elements; passivearm handles arms "
                             f"of at most {MAX_JOINTS} joints: model fewer")
    return text


def check_inertial(label: str, where: str, mass: float, inertia) -> None:
    """A rigid body's mass (kg) and rotational inertia about its centre of mass (3, 3) kg m^2
    are physical: finite, mass >= 0, the tensor symmetric with principal moments >= 0 that
    obey the triangle inequality (I1 + I2 >= I3 for every ordering).
    :class:`NonFiniteError` or :class:`ModelError` naming ``where`` in ``label``."""
    I = np.asarray(inertia, dtype=float)
    if not np.isfinite(mass):
        raise NonFiniteError(f"{label}: {where}: mass {mass} is not finite")
    if not np.all(np.isfinite(I)):
        raise NonFiniteError(f"{label}: {where}: the inertia is not finite")
    if mass < 0:
        raise ModelError(f"{label}: {where}: mass {mass:g} kg is negative; masses are >= 0")
    scale = max(float(np.max(np.abs(I))), 1e-300)
    if np.max(np.abs(I - I.T)) > 1e-9 * scale:
        raise ModelError(f"{label}: {where}: the inertia tensor is not symmetric")
    ev = np.linalg.eigvalsh(0.5 * (I + I.T))
    tol = 1e-9 * scale
    if ev[0] < -tol:
        raise ModelError(f"{label}: {where}: the inertia has a negative principal moment "
                         f"{ev[0]:.3g} kg m^2; principal moments must be >= 0")
    if ev[0] + ev[1] < ev[2] - tol:
        raise ModelError(
            f"{label}: {where}: principal moments {ev.round(12).tolist()} kg m^2 violate the "
            "triangle inequality I1 + I2 >= I3 (no rigid body has them); fix the inertia")


def check_mass_matrix(arm, label: str) -> None:
    """The arm's M(q) is finite, symmetric and positive definite at a few postures (zero,
    and two fixed others): :class:`ModelError` if not (a link without mass or inertia, a
    negative mass, a zero joint axis). Called by every arm source at load."""
    n = arm.n
    rng = np.random.default_rng(12345)
    for q in (np.zeros(n), np.full(n, 0.5), rng.uniform(-2.0, 2.0, n)):
        M = np.asarray(arm.mass_matrix(q), dtype=float)
        if M.shape != (n, n) or not np.all(np.isfinite(M)):
            raise NonFiniteError(f"{label}: the inertia matrix M(q) is not finite at q="
                                 f"{q.round(3).tolist()}; check masses, inertias and armature")
        scale = max(float(np.max(np.abs(np.diag(M)))), 1e-300)
        if np.max(np.abs(M - M.T)) > 1e-9 * scale:
            raise ModelError(f"{label}: the inertia matrix M(q) is not symmetric")
        ev = np.linalg.eigvalsh(0.5 * (M + M.T))
        if not ev[0] > 1e-12 * scale:
            raise ModelError(
                f"{label}: the inertia matrix M(q) is not positive definite at q="
                f"{q.round(3).tolist()} (smallest eigenvalue {ev[0]:.3g} kg m^2): a link has "
                "no mass or inertia about its joint, or a parameter is negative; fix the model")


#: the most joints an arm may have: its mass matrix (n, n) and the workspaces of the law and
#: the rollouts grow as n^2 (8 MiB at this bound; a 10^6-joint arm would need 7 TiB), so a
#: larger one is refused where its actuation is declared, before anything of size n^2
MAX_JOINTS = 1024


@dataclass(frozen=True)
class Actuation:
    """Which joints have motors and which have brakes.

    Parameters
    ----------
    n : int
        Number of joints.
    passive : tuple of int
        Indices (0-based, ascending) of the passive joints; the others are active.
    brakes : tuple of int
        Indices of the passive joints that have a holding brake (a subset of ``passive``).
    torque_limit : tuple of float
        Per active joint, in the order of ``active``: the largest |tau| the motor gives (N m);
        ``inf`` for none.
    """

    n: int
    passive: tuple[int, ...]
    brakes: tuple[int, ...] = ()
    torque_limit: tuple[float, ...] = field(default=())

    def __post_init__(self):
        if not 1 <= int(self.n) <= MAX_JOINTS:
            from passivearm._files import size_text

            raise ActuationError(
                f"an arm with {self.n} joints is beyond passivearm's limit of {MAX_JOINTS} "
                f"joints (its n x n matrices grow as n^2: {size_text(8.0 * self.n ** 2)} each "
                "here); model fewer joints"
                if self.n > MAX_JOINTS else f"an arm needs at least one joint, not {self.n}")
        passive = tuple(sorted(int(i) for i in self.passive))
        brakes = tuple(sorted(int(i) for i in self.brakes))
        if len(set(passive)) != len(passive) or any(i < 0 or i >= self.n for i in passive):
            raise ActuationError(
                f"passive joints {list(self.passive)} must be distinct indices in 0..{self.n - 1}"
            )
        if len(passive) >= self.n:
            raise ActuationError(
                f"an arm with {self.n} joints needs at least one active joint; "
                f"all are passive ({list(passive)})"
            )
        bad = [i for i in brakes if i not in passive]
        if bad:
            raise ActuationError(
                f"brakes {bad} are on active joints; brakes go on passive joints {list(passive)}"
            )
        r = self.n - len(passive)
        limit = tuple(float(x) for x in self.torque_limit) or (np.inf,) * r
        if len(limit) != r:
            raise ActuationError(f"torque_limit has {len(limit)} entries; the arm has {r} motors")
        if any(not (x > 0) for x in limit):
            raise ActuationError(f"torque limits must be positive (inf for none), got {limit}")
        object.__setattr__(self, "passive", passive)
        object.__setattr__(self, "brakes", brakes)
        object.__setattr__(self, "torque_limit", limit)

    @property
    def active(self) -> tuple[int, ...]:
        """Indices of the active (motorised) joints, ascending."""
        return tuple(i for i in range(self.n) if i not in self.passive)

    @property
    def r(self) -> int:
        """Number of motors."""
        return self.n - len(self.passive)

    @property
    def torque_limit_array(self) -> np.ndarray:
        """Torque limits as an array, shape (r,), N m."""
        return np.asarray(self.torque_limit, dtype=float)

    def replace(self, **changes) -> Actuation:
        """A copy with some fields changed (``passive``, ``brakes``, ``torque_limit``)."""
        d: dict[str, Any] = {"n": self.n, "passive": self.passive, "brakes": self.brakes,
             "torque_limit": self.torque_limit}
        if "passive" in changes and "torque_limit" not in changes:
            d["torque_limit"] = ()
        d.update(changes)
        return Actuation(**d)


class Arm(ABC):
    """A serial arm with n joints, some of them passive.

    Subclasses provide :meth:`mass_matrix`, :meth:`bias` and :meth:`coordinates`. Arrays are
    float64: q, qd of shape (n,) in rad and rad/s; M of shape (n, n) in kg m^2; b of shape
    (n,) in N m. On a slide (prismatic) joint, :attr:`joint_kinds` ``"slide"``, the joint's
    entries are in m, m/s, kg and N instead: tau is the generalized force, a torque (N m)
    on a hinge and a force (N) on a slide (:func:`joint_units`).
    """

    #: joint names, length n
    joint_names: tuple[str, ...]
    #: actuation data
    actuation: Actuation

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        """``"hinge"`` (rad, N m) or ``"slide"`` (m, N) per joint; every joint of the base
        class is a hinge (URDF and MJCF arms read it from the file)."""
        return self.__dict__.get("joint_kinds") or ("hinge",) * self.n

    @joint_kinds.setter
    def joint_kinds(self, value) -> None:
        self.__dict__["joint_kinds"] = tuple(value)

    @abstractmethod
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), shape (n, n), kg m^2, rotor inertia included (symmetric positive definite)."""

    @abstractmethod
    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """b(q, qd) = Coriolis/centrifugal + gravity + friction torques, shape (n,), N m."""

    def mass_and_bias(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M(q), b(q, qd)) in one call; subclasses may share work between the two."""
        return self.mass_matrix(q), self.bias(q, qd)

    @abstractmethod
    def coordinates(self, names: Sequence) -> CoordinateSet:
        """The operational coordinates ``names`` (e.g. ``["x", "y"]``) of this arm."""

    def with_actuation(self, *, passive=None, brakes=None, torque_limit=None) -> Arm:
        """A copy of this arm with other passive joints, brakes or torque limits.

        Joints may be given by index or by name.
        """
        changes: dict[str, tuple] = {}
        if passive is not None:
            changes["passive"] = tuple(self.joint_index(j) for j in passive)
        if brakes is not None:
            changes["brakes"] = tuple(self.joint_index(j) for j in brakes)
        if torque_limit is not None:
            changes["torque_limit"] = tuple(np.broadcast_to(
                np.asarray(torque_limit, float),
                (self.n - len(changes.get("passive", self.actuation.passive)),)))
        elif "passive" in changes:
            changes["torque_limit"] = self._limits_for(changes["passive"])
        new = copy.copy(self)
        new.actuation = self.actuation.replace(**changes)
        return new

    def _limits_for(self, passive) -> tuple[float, ...]:
        """Torque limits (r,) when the passive joints become ``passive``: an arm whose
        current limits are its file's (``file_torque_limit``, loaded arms) keeps the file's
        at the new active joints; other arms have none (inf)."""
        fl = getattr(self, "file_torque_limit", None)
        act = [i for i in range(self.n) if i not in set(passive)]
        if fl is None:
            return ()
        fl = np.asarray(fl, float)
        cur = self.actuation.torque_limit_array
        if np.array_equal(cur, fl[list(self.actuation.active)]):
            return tuple(float(fl[i]) for i in act)
        return ()

    def joint_index(self, joint) -> int:
        """Index of a joint given by name or index; :class:`UnknownNameError` if none."""
        if isinstance(joint, (int, np.integer)):
            if 0 <= int(joint) < self.n:
                return int(joint)
            raise UnknownNameError(f"joint index {joint} out of range 0..{self.n - 1}")
        try:
            return self.joint_names.index(joint)
        except ValueError:
            raise UnknownNameError(
                f"unknown joint {joint!r}; this arm's joints are {list(self.joint_names)}"
            ) from None

    # -- checks used by every consumer of states --------------------------------------------
    def check_state(self, q, qd=None) -> tuple[np.ndarray, np.ndarray]:
        """q, qd as float arrays of shape (n,) (qd default zero); :class:`InputError` for a
        wrong type or shape, :class:`NonFiniteError` for NaN/inf."""
        from passivearm._checks import F64, real_array

        if (type(q) is np.ndarray and q.dtype is F64 and q.shape == (self.n,)
                and (qd is None or (type(qd) is np.ndarray and qd.dtype is F64
                                    and qd.shape == q.shape))):
            # the common case: native float64 arrays of the right shape; a finite sum proves
            # every entry finite
            qd = np.zeros(self.n) if qd is None else qd
            if math.isfinite(sum(q.tolist()) + sum(qd.tolist())):
                return q, qd
        q = real_array("q", q, (self.n,), finite=False)
        qd = np.zeros(self.n) if qd is None else real_array("qd", qd, (self.n,), finite=False)
        if not (np.isfinite(q).all() and np.isfinite(qd).all()):
            raise NonFiniteError(f"state is not finite: q={q.tolist()}, qd={qd.tolist()}")
        return q, qd

    def kinetic_energy(self, q, qd) -> float:
        """T = 1/2 qd^T M(q) qd, J."""
        return 0.5 * float(qd @ self.mass_matrix(q) @ qd)

    def potential_energy(self, q) -> float:
        """Gravitational potential energy, J (0 for a horizontal arm)."""
        return 0.0


class CoordinateSet(ABC):
    """Operational coordinates p = f(q) of one arm (docs/method.md section 2).

    ``names`` lists the k components. :meth:`evaluate` returns the value p (k,), the Jacobian
    J = dp/dq (k, n) and Jdot qd (k,), so that pdd = J qdd + Jdot qd. Units are those of each
    component (m for positions, rad for angles).
    """

    names: tuple[str, ...]
    arm: Arm

    @abstractmethod
    def evaluate(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p, J, Jdot qd) at the state (q, qd)."""

    def value(self, q: np.ndarray) -> np.ndarray:
        """p = f(q), shape (k,)."""
        return self.evaluate(q, np.zeros_like(np.asarray(q, float)))[0]

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J = df/dq, shape (k, n)."""
        return self.evaluate(q, np.zeros_like(np.asarray(q, float)))[1]

    def index(self, name: str) -> int:
        """Position of component ``name``; :class:`UnknownNameError` if absent."""
        try:
            return self.names.index(name)
        except ValueError:
            raise UnknownNameError(
                f"unknown coordinate {name!r}; available: {list(self.names)}"
            ) from None

    def subset(self, names: Sequence[str]) -> CoordinateSet:
        """The coordinates ``names`` (a reordering or subset) as a new set."""
        return self.arm.coordinates(list(names))

    def __len__(self) -> int:
        return len(self.names)


#: units of (position, velocity, generalized force) per joint kind
JOINT_UNITS = {"hinge": ("rad", "rad/s", "N m"), "slide": ("m", "m/s", "N")}


def joint_units(kind: str) -> tuple[str, str, str]:
    """(position, velocity, force) units of a ``"hinge"`` or ``"slide"`` joint: a hinge's
    generalized force is a torque (N m), a slide's a force (N)."""
    return JOINT_UNITS.get(kind, JOINT_UNITS["hinge"])
