"""What a picture of a run shows at each instant: :class:`RunDrawing`.

For the drawn samples k (all of them, or those nearest below chosen times: the run is sample
and hold, so the state at time t is the last sample at or before t):

    points[k] = (base, o_1, ..., o_n, tip)      (m + 2, d) world positions, m
    axes[k]   = (a_1, ..., a_n)                 (n, 3) unit joint axes (spatial arms only)

with o_j the origin of joint j and d = 2 for the closed-form planar arms (x, y in the arm's
plane: ``PlanarArm.joint_positions``), d = 3 for arms from URDF/MJCF files (joint frames from
the arm's own kinematics, ``frame_motion``; a joint's axis is its column of the angular
Jacobian). A file arm whose joint axes all lie along one world axis and which stays in one
plane normal to it (e.g. ``planar3_rrp.xml``) is drawn in 2-D in that plane. The tip is the
last frame of the chain (URDF: the last link; MJCF: the last site, else the last body).
Joint kinds (active, passive, passive with brake) and the brake states come from the arm's
actuation and the run's ``locked`` column. The drawn path and target are those of the
"tracked" point: the frame whose position is controlled (``hand.x``, ...), else the tip; the
target is ``meta['goal']`` (x, y) of a point-to-point run, or the references of the
controlled components (``x``, ``y`` of a planar arm, ``frame.x``, ``.y``, ``.z``), NaN for
the components that are not controlled.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from passivearm.errors import ModelError, ModelFileError, PassiveArmError


def load_named_arm(name):
    """An arm from a name: ``"paper"`` (the paper's arm), a shipped model file
    (``"spatial6_failed.xml"``, see :mod:`passivearm.data.models`) or a path to a ``.urdf``
    or MJCF ``.xml`` file."""
    if not isinstance(name, (str, Path)):
        return name
    s = str(name)
    if s in ("paper", "arai-tachi-1991"):
        from passivearm.model.planar import paper_arm

        return paper_arm()
    p = Path(s)
    if not p.exists():  # a FIFO or a device named here is refused below, not looked up
        from passivearm.data.models import path as shipped

        try:
            p = shipped(s)
        except ModelFileError:
            raise ModelFileError(f"--arm {s}: no such file and no shipped model of that name; "
                                 "give 'paper', a shipped model such as spatial6_failed.xml, "
                                 "or a .urdf/.xml path") from None
    from passivearm._files import open_regular

    with open_regular(p, "arm file", "model", error=ModelFileError) as f:
        text = f.read(2000).decode("utf-8", "replace")
    if p.suffix == ".urdf" or "<robot" in text:
        from passivearm.model.urdf import load_urdf

        return load_urdf(p)
    from passivearm.model.mjcf import load_mjcf

    return load_mjcf(p)


def _spec_lengths(spec):
    if spec and spec.get("type") == "planar":
        from passivearm.model.planar import LENGTH

        return np.asarray(spec["params"], float)[:, LENGTH]
    return None


def resolve_arm(result, arm=None):
    """The arm to draw ``result`` with: ``arm`` (an Arm or a name for
    :func:`load_named_arm`) checked against the run, else the run's recorded ``arm_spec``.

    Raises :class:`~passivearm.errors.ModelError` (one line) when the arm is not the one that
    made the run (other joints, other passive joints, other link lengths) or when the run
    records no arm and none is given.
    """
    from passivearm.model.describe import arm_from_spec, describe_arm

    spec = result.arm_spec
    if arm is None:
        if spec is None:
            raise ModelError("the run file records no arm (saved by an older passivearm or "
                             "for an arm of your own); name it: --arm paper, --arm "
                             "spatial6_failed.xml or --arm FILE.urdf")
        return arm_from_spec(spec)
    label = arm if isinstance(arm, (str, Path)) else getattr(arm, "name", type(arm).__name__)
    arm = load_named_arm(arm)
    run_joints = list(result.joint_names)
    if list(arm.joint_names) != run_joints:
        raise ModelError(f"the run was made by an arm with joints {run_joints}, but {label} "
                         f"has joints {list(arm.joint_names)}; name the arm that made the run")
    if spec is not None:
        if list(spec.get("passive", arm.actuation.passive)) != list(arm.actuation.passive):
            raise ModelError(f"the run's arm has passive joints {spec.get('passive')}, "
                             f"{label} has {list(arm.actuation.passive)}; name the arm that "
                             "made the run")
        mine = _spec_lengths(describe_arm(arm))
        theirs = _spec_lengths(spec)
        if (mine is None) != (theirs is None) or (
                mine is not None and not np.allclose(mine, theirs, rtol=1e-9, atol=1e-12)):
            raise ModelError(f"the run was made by another arm ({spec.get('name')!r}, link "
                             f"lengths {None if theirs is None else theirs.tolist()}) than "
                             f"{label}; name the arm that made the run")
    return arm


def _world_plane(points, axes, tol: float = 1e-9):
    """For a file arm that moves in a world coordinate plane (every joint axis along one world
    axis, every point at one height along it): (the two kept axes' indices, their names),
    else None."""
    a = np.abs(axes.reshape(-1, 3))
    for k in range(3):
        if np.all(a[:, k] > 1 - tol):
            height = points[:, :, k]
            span = max(float(np.ptp(points)), 1e-3)
            if np.ptp(height) <= tol * span * 1e3:
                keep = [i for i in range(3) if i != k]
                return keep, tuple("xyz"[i] for i in keep)
    return None


def _arm_label(arm, result) -> str:
    """A short name of the arm: its ``name``, else its model file's stem."""
    name = getattr(arm, "name", None)
    if name:
        return str(name)
    spec = result.arm_spec or {}
    src = str(spec.get("source") or getattr(arm, "source", "") or result.meta.get("arm", ""))
    return Path(src).stem if src and not src.startswith("<") else (src or "arm")


def _chain_frames(arm) -> tuple[list[str], str]:
    """(frame at each joint's origin, tip frame) of a URDF or MJCF arm."""
    kind = type(arm).__name__
    names = list(arm.frame_names())
    if kind == "UrdfArm":
        joints = list(arm.joint_names)  # Pinocchio names a frame after each joint
        tip = names[-1]
        return joints, tip
    if kind == "MjcfArm":
        import mujoco

        m = arm.model
        joints = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.jnt_bodyid[j]))
                  for j in range(m.njnt)]
        if m.nsite:
            tip = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, m.nsite - 1)
        else:
            tip = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.nbody - 1)
        return joints, tip
    raise ModelError(f"cannot draw an arm of type {kind}: the viewer draws PlanarArm, URDF "
                     "and MJCF arms")


@dataclass
class RunDrawing:
    """The drawn samples of a run (module doc).

    Attributes
    ----------
    kind : ``"planar"`` (d = 2) or ``"spatial"`` (d = 3).
    index : (F,) indices of the drawn samples in the run.  t : (F,) their times, s.
    points : (F, n + 2, d) base, joint origins and tip, m.
    axes : (F, n, 3) joint axes (spatial) or None.
    passive, brakes : (n,) bool, which joints are passive / have a brake.
    locked : (F, n) bool brake states.
    target : (F, d) the tip's target (NaN where a component has none) or None.
    joint_names, tip_name : names.  arm_name : the arm's name.  goal : (d,) or None.
    tracked : (F, d) the point whose path and target are drawn: the frame whose x, y, z
    are controlled, else the tip; ``tracked_name`` its frame.
    plane_axes : the world axes of a planar drawing's (horizontal, vertical), e.g.
    ("x", "z") for a file arm moving in the x-z plane.
    """

    kind: str
    index: np.ndarray
    t: np.ndarray
    points: np.ndarray
    axes: np.ndarray | None
    passive: np.ndarray
    brakes: np.ndarray
    locked: np.ndarray
    target: np.ndarray | None
    joint_names: tuple[str, ...]
    tip_name: str = "tip"
    arm_name: str = ""
    goal: np.ndarray | None = None
    tracked: np.ndarray | None = None
    tracked_name: str = "tip"
    plane_axes: tuple[str, str] = ("x", "y")
    extra: dict = field(default_factory=dict)

    @property
    def tip(self) -> np.ndarray:
        """(F, d) tip positions, m."""
        return self.points[:, -1]

    @property
    def dim(self) -> int:
        return self.points.shape[2]

    def bounds(self, margin: float = 0.08) -> tuple[np.ndarray, np.ndarray]:
        """(lo (d,), hi (d,)) of every drawn point, the target and the base, widened by
        ``margin`` of the largest extent, m."""
        pts = self.points.reshape(-1, self.dim)
        extra: list = [np.zeros((1, self.dim)), self.tracked]
        if self.target is not None:
            tg = self.target[np.all(np.isfinite(self.target), axis=1)]
            extra.append(tg)
        allp = np.vstack([pts] + extra)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        span = float(np.max(hi - lo)) or 1.0
        return lo - margin * span, hi + margin * span

    @classmethod
    def from_result(cls, result, arm=None, *, times=None, max_samples: int | None = None
                    ) -> RunDrawing:
        """Draw ``result`` (a :class:`~passivearm.sim.SimResult`) with ``arm`` (default: the
        recorded one, :func:`resolve_arm`) at the samples nearest at or below ``times`` (s),
        or at every sample, thinned to at most ``max_samples`` (the last is always kept).
        """
        arm = resolve_arm(result, arm)
        N = len(result.t)
        if N == 0:
            raise ModelError("the run has no samples to draw")
        if times is not None:
            idx = np.searchsorted(result.t, np.asarray(times, float) + 1e-12, side="right") - 1
            idx = np.clip(idx, 0, N - 1)
        elif max_samples is not None and N > max_samples:
            step = int(np.ceil((N - 1) / (max_samples - 1)))
            idx = np.unique(np.append(np.arange(0, N, step), N - 1))
        else:
            idx = np.arange(N)
        q = result.q[idx]
        from passivearm.model.planar import PlanarArm

        n = arm.n
        if isinstance(arm, PlanarArm):
            kind = "planar"
            jp = np.array([arm.joint_positions(qk) for qk in q])  # (F, n+1, 2)
            points = np.concatenate([jp[:, :1], jp], axis=1)
            axes = None
            tip_name = tracked_name = "tip"
            tracked = points[:, -1]
        else:
            kind = "spatial"
            joints, tip_name = _chain_frames(arm)
            frames = list(joints) + [tip_name]
            # the frame whose position is controlled (its path and target are drawn)
            ctrl_frames = [c.rpartition(".")[0] for c in result.controlled
                           if c.rpartition(".")[2] in ("x", "y", "z")]
            tracked_name = next((f for f in ctrl_frames if arm.has_frame(f)), tip_name)
            if tracked_name != tip_name:
                frames.append(tracked_name)
            points = np.zeros((len(idx), n + 2, 3))
            tracked = np.zeros((len(idx), 3))
            axes = np.zeros((len(idx), n, 3))
            zero = np.zeros(n)
            for k, qk in enumerate(q):
                try:
                    fm = arm.frame_motion(frames, qk, zero)
                except PassiveArmError:
                    raise
                except Exception as e:  # an engine refusing the state
                    raise ModelError(f"cannot evaluate the arm's frames at sample "
                                     f"{int(idx[k])}: {e}") from None
                for j, f in enumerate(fm[:n + 1]):
                    points[k, j + 1] = f.position
                tracked[k] = fm[-1].position
                for j in range(n):
                    a = fm[j].jac_ang[:, j]
                    nrm = np.linalg.norm(a)
                    axes[k, j] = a / nrm if nrm > 0 else (0.0, 0.0, 1.0)
        plane_axes = ("x", "y")
        if kind == "spatial":
            flat = _world_plane(points, axes)
            if flat is not None:
                keep, plane_axes = flat
                kind = "planar"
                points = points[:, :, keep]
                tracked = tracked[:, keep]
                axes = None
        act = arm.actuation
        passive = np.zeros(n, bool)
        passive[list(act.passive)] = True
        brakes = np.zeros(n, bool)
        brakes[list(act.brakes)] = True
        d = points.shape[2]
        goal = None
        g = result.meta.get("goal") if isinstance(result.meta, dict) else None
        if g is not None and len(g) in (2, 3):
            goal = np.full(d, np.nan)
            goal[:len(g)] = g
            if d == 3 and len(g) == 2:
                goal[2] = 0.0
        target = None
        comps = {}
        frame_arm = not isinstance(arm, PlanarArm)
        names = plane_axes if kind == "planar" else ("x", "y", "z")
        for i, c in enumerate(result.controlled):
            base, _, comp = c.rpartition(".")
            if not frame_arm and c in ("x", "y"):
                comps[("x", "y").index(c)] = i
            elif frame_arm and base == tracked_name and comp in names:
                comps[names.index(comp)] = i
        if comps and result.ref.size:
            target = np.full((len(idx), d), np.nan)
            for axis, i in comps.items():
                target[:, axis] = result.ref[idx, i]
        if goal is not None:
            target = np.broadcast_to(goal, (len(idx), d)).copy()
        return cls(kind=kind, index=idx, t=np.asarray(result.t)[idx], points=points,
                   axes=axes, passive=passive, brakes=brakes,
                   locked=np.asarray(result.locked, bool)[idx], target=target,
                   joint_names=tuple(result.joint_names), tip_name=tip_name,
                   tracked=tracked, tracked_name=tracked_name, plane_axes=plane_axes,
                   arm_name=_arm_label(arm, result),
                   goal=goal, extra={"arm": arm})
