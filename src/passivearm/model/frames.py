"""Operational coordinates on the frames of an arm loaded from a model file (URDF, MJCF).

A component is named by a frame (a URDF link or fixed frame, an MJCF site or body) and what
to take of it, or by a joint name alone:

=================  ========================================================================
``"tool.x"``       x of the frame's origin in the world (likewise ``.y``, ``.z``), m
``"tool.rx"``      roll of the frame's world rotation (likewise ``.ry`` pitch, ``.rz`` yaw), rad
``"link2.angle"``  planar arms only: the frame's rotation angle about the plane normal, rad
``"joint2"``       the angle of that joint, rad
=================  ========================================================================

For a position component p = e . o(q), with o the frame origin in world axes::

    J = e . J_lin(q)          Jdot qd = e . a_lin(q, qd)|_{qdd = 0}

where J_lin is the engine's frame Jacobian in world-aligned axes (Pinocchio
LOCAL_WORLD_ALIGNED, MuJoCo mj_jacSite/mj_jacBody) and a_lin the classical acceleration of
the origin at qdd = 0 (Pinocchio getFrameClassicalAcceleration, MuJoCo mj_jacDot qd).

For a planar arm every joint axis supporting the frame is parallel to a unit normal n, so
the angular velocity is n (s . qd) with s_i = +1, -1 or 0 and the angle is linear in q::

    theta(q) = theta_0 + s . q,   J = s^T,   Jdot qd = 0

n is the axis of the first joint that turns the frame, with its sign (an arm in the x-z plane
with axes along +y measures angles about +y: from x towards -z). theta_0 is the frame's angle
at q = 0, measured about n from the world x axis (projected on the plane; world y when n is
along x) to the frame's own x axis (or y when x is along n). Slide joints do not turn the
frame (s_i = 0). The linear form keeps theta
continuous past +-pi, as the closed-form planar arm's link angles are.

Orientation: roll-pitch-yaw (rx, ry, rz) = (a, b, c) of the frame's world rotation in the URDF
``rpy`` convention (fixed axes X, then Y, then Z)::

    R(q) = Rz(c) Ry(b) Rx(a)          a = atan2(R32, R33), b = atan2(-R31, hypot(R11, R21)),
                                      c = atan2(R21, R11)

With the world angular velocity w = J_ang qd (rad/s) and E the map from rpy rates to w::

    (a, b, c)' = E^-1 w,   E^-1 = [[ cos c / cos b,  sin c / cos b, 0],
                                   [-sin c,          cos c,         0],
                                   [ cos c tan b,    sin c tan b,   1]]

    J = E^-1 J_ang            Jdot qd = E^-1 a_ang + (dE^-1/db b' + dE^-1/dc c') w

with a_ang the frame's angular acceleration at qdd = 0 (Jdot_ang qd, rad/s^2). The
parametrisation is singular at pitch b = +-90 deg (cos b = 0: roll and yaw turn about the same
axis): :meth:`FrameCoordinates.evaluate` refuses a posture within ``RPY_MIN_COS`` of it
(:class:`~passivearm.errors.DynamicSingularityError`), and
:meth:`FrameCoordinates.orientation_margin` (min |cos b|) lets the advice treat a set as
singular well before (``passivearm.analysis.advise``). Roll and yaw are continuous on the
branch c0 +- pi around their value c0 at a reference posture ``about`` (default q = 0; give the
operating posture): y = c0 + wrap(raw - c0), so a tool pointing down (roll near +-pi) does not
jump by 2 pi as it moves. The per-step compiled path (:func:`model_terms_kernel`) and the
symbolic model (codegen, compiled rollouts) have no orientation rows: a set with one runs on
the readable path (``evaluate``), and :meth:`FrameCoordinates.compiled_plan` refuses it.

The arm supplies the engine side through the small protocol :class:`FrameKinematics`.

The per-step hot path (:func:`passivearm.kernels.frames.model_terms_kernel`, used by the
arms' ``terms_evaluator``) assembles M, b and these coordinates from the engine's raw arrays
in one compiled call. (The coordinates of an arm's own frames live with the arm, in the model
layer.)
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol

import numpy as np

from passivearm.errors import (
    ConfigError,
    DynamicSingularityError,
    NonFiniteError,
    UnknownNameError,
    UnsupportedArmError,
)
from passivearm.kernels.frames import (  # noqa: F401  (re-exported)
    ROW_ANGLE,
    ROW_JOINT,
    ROW_POS,
    model_terms_kernel,
    pin_configuration,
)
from passivearm.model.base import Arm, CoordinateSet

_AXES = {"x": 0, "y": 1, "z": 2}
_ROT = {"rx": 0, "ry": 1, "rz": 2}
#: |cos(pitch)| below which roll-pitch-yaw coordinates are refused (pitch within 0.06 deg of
#: +-90 deg, the parametrisation's singularity)
RPY_MIN_COS = 1e-3
_PARALLEL_TOL = 1e-9


class FrameMotion(NamedTuple):
    """Kinematics of one frame at a state (q, qd), world-aligned axes.

    Attributes
    ----------
    position : (3,) origin, m.
    rotation : (3, 3) frame axes as columns in world coordinates.
    jac_lin : (3, n) d(origin)/dq, m/rad.
    jac_ang : (3, n) angular-velocity Jacobian, rad/s per rad/s.
    acc_lin : (3,) origin acceleration at qdd = 0 (Jdot_lin qd), m/s^2.
    acc_ang : (3,) angular acceleration at qdd = 0 (Jdot_ang qd), rad/s^2.
    """

    position: np.ndarray
    rotation: np.ndarray
    jac_lin: np.ndarray
    jac_ang: np.ndarray
    acc_lin: np.ndarray
    acc_ang: np.ndarray


class FrameKinematics(Protocol):
    """What an arm provides for :class:`FrameCoordinates`."""

    joint_names: tuple[str, ...]

    def has_frame(self, name: str) -> bool:
        """Whether ``name`` is a frame (link, site, body) of the arm."""

    def frame_names(self) -> tuple[str, ...]:
        """All frame names."""

    def frame_motion(self, frames: Sequence[str], q: np.ndarray,
                     qd: np.ndarray) -> list[FrameMotion]:
        """:class:`FrameMotion` of each frame at (q, qd), from one kinematics pass."""


def _planar_angle_setup(arm, frame: str) -> tuple[np.ndarray, np.ndarray, float]:
    """(n (3,), s (n,), theta_0) of a planar frame angle; UnknownNameError if not planar."""
    nq = arm.n
    # Two postures: parallel axes at q = 0 could be a coincidence of the posture.
    q_test = [np.zeros(nq), 0.37 * np.arange(1, nq + 1)]
    normal = None
    s = np.zeros(nq)
    for q in q_test:
        fm = arm.frame_motion([frame], q, np.zeros(nq))[0]
        Jw = fm.jac_ang
        for i in range(nq):
            col = Jw[:, i]
            norm = float(np.linalg.norm(col))
            if norm < _PARALLEL_TOL:
                continue
            if normal is None:
                normal = col / norm
            if np.linalg.norm(np.cross(col, normal)) > 1e-9 * max(1.0, norm):
                raise UnknownNameError(
                    f"coordinate '{frame}.angle' needs a planar arm, but the axis of joint "
                    f"{arm.joint_names[i]!r} is not parallel to the others; use positions "
                    f"or joint angles instead")
            s[i] = round(float(col @ normal))
            if abs(abs(float(col @ normal)) - 1.0) > 1e-9:
                raise UnknownNameError(
                    f"coordinate '{frame}.angle': joint {arm.joint_names[i]!r} does not turn "
                    f"the frame at unit rate; only revolute joints are supported")
    if normal is None:
        normal = np.array([0.0, 0.0, 1.0])
    R0 = arm.frame_motion([frame], np.zeros(nq), np.zeros(nq))[0].rotation
    return normal, s, _plane_angle(normal, R0)


def _plane_angle(normal: np.ndarray, R: np.ndarray) -> float:
    """Angle about ``normal`` from world x (projected) to the frame's x (or y) axis, rad."""
    ref = np.array([1.0, 0.0, 0.0])
    if np.linalg.norm(np.cross(ref, normal)) < 0.5:
        ref = np.array([0.0, 1.0, 0.0])
    u = ref - (ref @ normal) * normal
    u /= np.linalg.norm(u)
    w = R[:, 0] - (R[:, 0] @ normal) * normal
    if np.linalg.norm(w) < 0.5:
        w = R[:, 1] - (R[:, 1] @ normal) * normal
    w /= np.linalg.norm(w)
    return math.atan2(float(normal @ np.cross(u, w)), float(u @ w))


def rpy(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) (3,) rad of a rotation R (3, 3), R = Rz(yaw) Ry(pitch) Rx(roll)
    (URDF ``rpy``, fixed axes X-Y-Z); pitch in [-pi/2, pi/2], roll and yaw in (-pi, pi]."""
    return np.array([math.atan2(R[2, 1], R[2, 2]),
                     math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0])),
                     math.atan2(R[1, 0], R[0, 0])])


def rpy_rates(angles: np.ndarray, jac_ang: np.ndarray, acc_ang: np.ndarray, qd: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """(J (3, n), Jdot qd (3,)) of roll-pitch-yaw ``angles`` (3,) rad from the frame's world
    angular Jacobian J_ang (3, n) and angular acceleration at qdd = 0 a_ang (3,) rad/s^2::

        J = E^-1 J_ang,   Jdot qd = E^-1 a_ang + (dE^-1/db b' + dE^-1/dc c') w,  w = J_ang qd

    (module doc). The caller keeps cos b away from 0."""
    b, c = float(angles[1]), float(angles[2])
    cb, sb, cc, sc = math.cos(b), math.sin(b), math.cos(c), math.sin(c)
    tb = sb / cb
    Einv = np.array([[cc / cb, sc / cb, 0.0], [-sc, cc, 0.0], [cc * tb, sc * tb, 1.0]])
    w = jac_ang @ qd
    rates = Einv @ w
    db = np.array([[cc * sb, sc * sb, 0.0], [0.0, 0.0, 0.0], [cc, sc, 0.0]]) / (cb * cb)
    dc = np.array([[-sc / cb, cc / cb, 0.0], [-cc, -sc, 0.0], [-sc * tb, cc * tb, 0.0]])
    return Einv @ jac_ang, Einv @ acc_ang + (db * rates[1] + dc * rates[2]) @ w


def _wrap(x: float) -> float:
    """x wrapped to [-pi, pi)."""
    return (x + math.pi) % (2.0 * math.pi) - math.pi


class FrameCoordinates(CoordinateSet):
    """Operational coordinates p = f(q) on the frames and joints of a model-file arm.

    Parameters
    ----------
    arm : Arm implementing :class:`FrameKinematics` (``UrdfArm``, ``MjcfArm``).
    names : sequence of str, k component names (module doc), distinct.
    about : (n,) rad, the posture around which roll and yaw are continuous (their branch,
        module doc); default q = 0. Give the operating posture.

    Raises
    ------
    UnknownNameError
        A name that is neither a joint nor ``<frame>.<x|y|z|rx|ry|rz|angle>`` of an existing
        frame, or an ``.angle`` on a non-planar chain.
    ConfigError
        Repeated names or an empty list.
    """

    arm: FrameArm

    def __init__(self, arm: FrameArm, names: Sequence[str], *, about=None):
        names = tuple(str(nm) for nm in ([names] if isinstance(names, str) else names))
        if not names:
            raise ConfigError("coordinates: give at least one coordinate name")
        dup = sorted({nm for nm in names if names.count(nm) > 1})
        if dup:
            raise ConfigError(f"coordinates: names {dup} are repeated")
        self.arm = arm
        self.names = names
        frames: list[str] = []
        # (kind, index into frames or joint index, the kind's data: None, an axis, angle data)
        plan: list[tuple[str, int, Any]] = []
        for nm in names:
            if nm in arm.joint_names:
                plan.append(("joint", arm.joint_names.index(nm), None))
                continue
            frame, _, comp = nm.rpartition(".")
            if not frame or comp not in ("x", "y", "z", "rx", "ry", "rz", "angle"):
                raise UnknownNameError(
                    f"unknown coordinate {nm!r}: give a joint name {list(arm.joint_names)} or "
                    f"'<frame>.x|y|z|rx|ry|rz|angle'")
            if not arm.has_frame(frame):
                avail = list(arm.frame_names())
                shown = avail if len(avail) <= 12 else avail[:12] + ["..."]
                raise UnknownNameError(
                    f"unknown frame {frame!r} in coordinate {nm!r}; frames: {shown}")
            if frame not in frames:
                frames.append(frame)
            fi = frames.index(frame)
            if comp == "angle":
                plan.append(("angle", fi, _planar_angle_setup(arm, frame)))
            elif comp in _ROT:
                plan.append(("rot", fi, _ROT[comp]))
            else:
                plan.append(("pos", fi, _AXES[comp]))
        self._frames = tuple(frames)
        self._plan = tuple(plan)
        self._rot_frames = tuple(sorted({idx for kind, idx, _ in plan if kind == "rot"}))
        ref = np.zeros(arm.n) if about is None else arm.check_state(about)[0]
        self.about = ref
        self._centre = {}  # frame index -> rpy (3,) at ``about``: the branch centres
        if self._rot_frames:
            motions = arm.frame_motion(self._frames, ref, np.zeros(arm.n))
            for fi in self._rot_frames:
                self._centre[fi] = rpy(motions[fi].rotation)

    @property
    def has_orientation(self) -> bool:
        """Whether a component is an orientation (rx, ry, rz): the set then has no compiled
        plan (module doc)."""
        return bool(self._rot_frames)

    def _orientation(self, motions, qd):
        """frame index -> (rpy (3,) on the branch, J (3, n), Jdot qd (3,)); refuses the
        singularity (module doc)."""
        out = {}
        for fi in self._rot_frames:
            fm = motions[fi]
            raw = rpy(fm.rotation)
            cb = math.cos(raw[1])
            if abs(cb) < RPY_MIN_COS:
                raise DynamicSingularityError(
                    f"frame {self._frames[fi]!r} is at pitch {math.degrees(raw[1]):.2f} deg, "
                    "the roll-pitch-yaw singularity (+-90 deg) where .rx and .rz are "
                    "undefined; control .x/.y/.z or joint angles there, or a frame turned "
                    "away from it")
            c0 = self._centre[fi]
            ang = np.array([c0[i] + _wrap(raw[i] - c0[i]) for i in range(3)])
            J, a = rpy_rates(raw, fm.jac_ang, fm.acc_ang, qd)
            out[fi] = (ang, J, a)
        return out

    def orientation_margin(self, q) -> float:
        """min |cos(pitch)| over the frames with orientation components at q (1 without):
        how far the roll-pitch-yaw parametrisation is from its singularity (0 at +-90 deg)."""
        if not self._rot_frames:
            return 1.0
        q, qd = self.arm.check_state(q)
        motions = self.arm.frame_motion(self._frames, q, qd)
        return float(min(abs(math.cos(rpy(motions[fi].rotation)[1]))
                         for fi in self._rot_frames))

    def row_margins(self, q) -> np.ndarray:
        """(k,) per component: |cos(pitch)| of its frame for orientation rows, 1 otherwise
        (what :func:`~passivearm.control.law.measure_scales` skips near the singularity)."""
        out = np.ones(len(self.names))
        if not self._rot_frames:
            return out
        q, qd = self.arm.check_state(q)
        motions = self.arm.frame_motion(self._frames, q, qd)
        for row, (kind, idx, _) in enumerate(self._plan):
            if kind == "rot":
                out[row] = abs(math.cos(rpy(motions[idx].rotation)[1]))
        return out

    def evaluate(self, q, qd):
        """(p (k,), J (k, n), Jdot qd (k,)) at (q rad, qd rad/s); units per component.

        Raises :class:`~passivearm.errors.DynamicSingularityError` where a frame with
        orientation components is within ``RPY_MIN_COS`` of pitch +-90 deg (module doc)."""
        q, qd = self.arm.check_state(q, qd)
        k, n = len(self.names), self.arm.n
        p = np.empty(k)
        J = np.zeros((k, n))
        a = np.zeros(k)
        motions = self.arm.frame_motion(self._frames, q, qd) if self._frames else []
        rot = self._orientation(motions, qd)
        for row, (kind, idx, data) in enumerate(self._plan):
            if kind == "joint":
                p[row] = q[idx]
                J[row, idx] = 1.0
            elif kind == "pos":
                fm = motions[idx]
                p[row] = fm.position[data]
                J[row] = fm.jac_lin[data]
                a[row] = fm.acc_lin[data]
            elif kind == "rot":
                ang, Jr, ar = rot[idx]
                p[row] = ang[data]
                J[row] = Jr[data]
                a[row] = ar[data]
            else:
                _, s, theta0 = data
                p[row] = theta0 + float(s @ q)
                J[row] = s
        return p, J, a

    def compiled_plan(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows (k, 3) int64, S (k, n + 1)) of :func:`model_terms_kernel`: per component its
        kind (ROW_JOINT, ROW_POS, ROW_ANGLE), joint or frame index and axis; S holds the
        angle rows' s (n,) and theta_0 (last column), zero elsewhere.

        Raises :class:`~passivearm.errors.UnsupportedArmError` for a set with orientation
        components (rx, ry, rz): they have no compiled form (module doc)."""
        if self._rot_frames:
            rot = [nm for nm, (kind, _, _) in zip(self.names, self._plan, strict=True)
                   if kind == "rot"]
            raise UnsupportedArmError(
                f"orientation coordinates {rot} have no compiled or symbolic form; run them "
                "with simulate or simulate_mujoco (the readable path), or control positions "
                "and joint angles for compiled rollouts and C code")
        k, n = len(self.names), self.arm.n
        rows = np.zeros((k, 3), dtype=np.int64)
        S = np.zeros((k, n + 1))
        for i, (kind, idx, data) in enumerate(self._plan):
            if kind == "joint":
                rows[i] = (ROW_JOINT, idx, 0)
            elif kind == "pos":
                rows[i] = (ROW_POS, idx, data)
            else:
                _, s, theta0 = data
                rows[i] = (ROW_ANGLE, 0, 0)
                S[i, :n] = s
                S[i, n] = theta0
        return rows, S

    @property
    def frames(self) -> tuple[str, ...]:
        """The frames whose motion the coordinates need, in the order of the plan's indices."""
        return self._frames

    def __repr__(self):
        return f"FrameCoordinates({list(self.names)})"


class EngineTerms(ABC):
    """What the engines' per-step evaluators (:class:`~passivearm.model.urdf.UrdfTerms`,
    :class:`~passivearm.model.mjcf_arm.MjcfTerms`) share: ``engine(q, qd)`` (the engine's
    pass, the subclass's: (Mraw, nle, pos, jac, acc) as :func:`model_terms_kernel` takes
    them) and, from it, ``M, b, y, Jy, ay, yd = terms(q, qd)``. Subclasses set ``_jp``,
    ``_rows``, ``_S`` (the kernel's plan), ``_out`` (its preallocated outputs), ``_args``
    (the (arm, coords) they were made from), ``_unbounded`` and ``_idx_q`` (the engine's
    configuration layout)."""

    _jp: np.ndarray
    _rows: np.ndarray
    _S: np.ndarray
    _out: tuple
    _args: tuple
    _unbounded: np.ndarray
    _idx_q: np.ndarray

    @abstractmethod
    def engine(self, q, qd):
        """(Mraw, nle, pos, jac, acc) at (q, qd) from the engine."""

    def __reduce__(self):
        # rebuilt on copy and unpickling: the buffers alias the engine's data, which a copy
        # would not preserve
        return (type(self), self._args)

    def _configure(self, q, qd, out) -> None:
        """out <- the engine's configuration of q (cos, sin of continuous joints:
        :func:`~passivearm.kernels.frames.pin_configuration`); NonFiniteError on a
        non-finite state."""
        if not pin_configuration(q, qd, self._unbounded, self._idx_q, out):
            raise NonFiniteError(f"state is not finite: q={np.asarray(q).tolist()}, "
                                 f"qd={np.asarray(qd).tolist()}")

    def constants(self):
        """(jp (4, n), rows (k, 3), S (k, n + 1)): what :func:`model_terms_kernel` takes
        besides the engine's arrays and the state."""
        return self._jp, self._rows, self._S

    def __call__(self, q, qd):
        Mraw, nle, pos, jac, acc = self.engine(q, qd)
        model_terms_kernel(Mraw, nle, self._jp, self._rows, self._S, q, qd, pos, jac, acc,
                           *self._out)
        return self._out


class FrameArm(Arm):
    """An arm whose operational coordinates are frames computed by its engine (URDF arms
    through Pinocchio, MJCF arms through MuJoCo). Subclasses give ``frame_motion`` and
    ``_terms(coords)``, the one-pass evaluator of the control step."""

    #: the file path (or a label for XML text)
    source: str

    @abstractmethod
    def has_frame(self, name: str) -> bool:
        """Whether ``name`` is a frame (link, site, body) of the arm."""

    @abstractmethod
    def frame_names(self) -> tuple[str, ...]:
        """All frame names."""

    @abstractmethod
    def frame_motion(self, frames: Sequence[str], q: np.ndarray,
                     qd: np.ndarray) -> list[FrameMotion]:
        """:class:`FrameMotion` of each frame at (q, qd), from one kinematics pass."""

    @abstractmethod
    def _terms(self, coords: FrameCoordinates) -> EngineTerms:
        """The engine's one-pass evaluator of ``coords`` (see :meth:`terms_evaluator`)."""

    def coordinates(self, names, *, about=None):
        """Coordinates by name: ``"<frame>.x|y|z"`` (a URDF link, an MJCF site or body),
        ``"<frame>.rx|ry|rz"`` (its roll, pitch, yaw; branch around the posture ``about``),
        ``"<frame>.angle"`` (planar arms), or a joint name; see this module."""
        return FrameCoordinates(self, names, about=about)

    def terms_evaluator(self, coords):
        """The engine's evaluator ``f(q, qd) -> (M, b, y, J_y, Jdot_y qd, yd)`` for
        ``coords`` (a :class:`FrameCoordinates` of this arm without orientation components),
        or None for other coordinate sets (the readable path then runs them). Its outputs
        are preallocated and overwritten by each call."""
        if (not isinstance(coords, FrameCoordinates) or coords.arm is not self
                or coords.has_orientation):
            return None
        return self._terms(coords)

    def control_terms(self, coords, q, qd):
        """(M (n, n), b (n,), y (k,), J_y (k, n), Jdot_y qd (k,)) at (q, qd) in one engine
        pass: the numbers of :meth:`mass_and_bias` and ``coords.evaluate``.

        Raises :class:`~passivearm.errors.NonFiniteError` on a non-finite state or a wrong
        shape.
        """
        ev = self.terms_evaluator(coords)
        if ev is None:
            M, b = self.mass_and_bias(q, qd)
            return (M, b, *coords.evaluate(q, qd))
        q, qd = self.check_state(q, qd)
        return tuple(np.array(a) for a in ev(q, qd)[:5])

    def __repr__(self):
        return (f"{type(self).__name__}(source={self.source!r}, "
                f"joints={list(self.joint_names)}, "
                f"passive={[self.joint_names[i] for i in self.actuation.passive]})")


