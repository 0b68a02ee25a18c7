"""Plans of a brake point-to-point motion: :class:`Segment` (what one phase does),
:class:`Phase` (a timed entry of a schedule) and :class:`PTPPlan`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from passivearm.motion.reference import Quintic


# -- plans ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Segment:
    """One phase of a brake cycle (module doc).

    kind : ``"couple"``, ``"spin"``, ``"launch"``, ``"escape"``, ``"lock"``, ``"settle"``.
    joint : the released passive joint (couple, launch, escape), else -1.
    target : goal of the controlled coordinate of a couple phase (rad or m), or of q_j for a
        launch (rad).
    catch : lock the brake when q_j passes ``target`` (a goal inside the singular band).
    velocity : the motor speed a spin reaches, rad/s.
    nominal : planned duration, s.
    """

    kind: str
    joint: int = -1
    target: float = math.nan
    catch: bool = False
    velocity: float = 0.0
    nominal: float = 0.0


@dataclass(frozen=True)
class Phase:
    """A phase of the schedule: [t_start, t_end] s, the joints locked, the controlled
    coordinates and their reference: in an executed schedule the :class:`Quintic` (callable
    t -> (y, yd, ydd)) that ran, planned from the measured state at the phase's start; in a
    planned schedule a description (kind, target value, nominal duration)."""

    t_start: float
    t_end: float
    locked: tuple[str, ...]
    controlled: tuple[str, ...]
    reference: object = None
    kind: str = ""

    def as_dict(self) -> dict:
        """JSON-ready summary (the reference is described, not serialised)."""
        ref = None
        r = self.reference
        if isinstance(r, Quintic):
            ref = {"type": "quintic", "t0": r.t0, "duration": r.duration,
                   "start": r.y0.tolist(), "start_velocity": r.v0.tolist(),
                   "start_acceleration": r.a0.tolist(), "target": r.y1.tolist(),
                   "end_velocity": r.v1.tolist()}
        elif isinstance(r, tuple):
            ref = {"type": str(r[0]), "value": float(r[1]), "duration": float(r[2])}
        elif r is not None:
            ref = {"type": "description", "text": repr(r)}
        return {"kind": self.kind, "t_start": self.t_start, "t_end": self.t_end,
                "locked": list(self.locked), "controlled": list(self.controlled),
                "reference": ref}

    @classmethod
    def from_dict(cls, d: dict) -> Phase:
        """The phase :meth:`as_dict` described: a :class:`Quintic` reference is rebuilt
        exactly, a planned one as its (type, value, duration) tuple, another kind as its
        description text."""
        ref = d.get("reference")
        if ref is not None:
            if ref["type"] == "quintic":
                y0 = np.asarray(ref["start"], float)
                ref = Quintic(float(ref["t0"]), float(ref["duration"]), y0,
                              np.asarray(ref.get("start_velocity", np.zeros_like(y0)), float),
                              np.asarray(ref.get("start_acceleration", np.zeros_like(y0)),
                                         float),
                              np.asarray(ref["target"], float),
                              np.asarray(ref["end_velocity"], float))
            elif ref["type"] == "description":
                ref = ref["text"]
            else:
                ref = (ref["type"], float(ref["value"]), float(ref["duration"]))
        return cls(float(d["t_start"]), float(d["t_end"]), tuple(d["locked"]),
                   tuple(d["controlled"]), ref, d.get("kind", ""))


@dataclass(frozen=True)
class PTPPlan:
    """A planned brake cycle from a posture at rest to the tip goal.

    Attributes: goal (2,) m; q_start (n,) rad; q_goal (n,) rad, the posture the plan aims at;
    segments (tuple of :class:`Segment`); schedule (tuple of :class:`Phase`, nominal times).
    """

    goal: np.ndarray
    q_start: np.ndarray
    q_goal: np.ndarray
    segments: tuple[Segment, ...]
    schedule: tuple[Phase, ...] = field(default=())

    def as_dict(self) -> dict:
        """Plain data (lists, numbers, strings) that :meth:`from_dict` rebuilds the plan
        from exactly: goal m, q_start and q_goal rad, segments, schedule."""
        return {"goal": np.asarray(self.goal).tolist(),
                "q_start": np.asarray(self.q_start).tolist(),
                "q_goal": np.asarray(self.q_goal).tolist(),
                "segments": [dataclasses.asdict(s) for s in self.segments],
                "schedule": [p.as_dict() for p in self.schedule]}

    @classmethod
    def from_dict(cls, d: dict) -> PTPPlan:
        """The plan :meth:`as_dict` described."""
        return cls(np.asarray(d["goal"], float), np.asarray(d["q_start"], float),
                   np.asarray(d["q_goal"], float),
                   tuple(Segment(str(s["kind"]), int(s["joint"]), float(s["target"]),
                                 bool(s["catch"]), float(s["velocity"]), float(s["nominal"]))
                         for s in d["segments"]),
                   tuple(Phase.from_dict(p) for p in d["schedule"]))

    @property
    def duration(self) -> float:
        """Nominal duration of the schedule, s."""
        return self.schedule[-1].t_end if self.schedule else 0.0

    @property
    def brake_cycles(self) -> int:
        """Number of brake releases planned."""
        return sum(s.kind in ("couple", "launch", "escape") and (
            i == 0 or self.segments[i - 1].kind not in ("couple", "launch", "escape")
            or self.segments[i - 1].joint != s.joint) for i, s in enumerate(self.segments))


