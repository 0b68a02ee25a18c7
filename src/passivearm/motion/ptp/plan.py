"""Plans of a brake point-to-point motion: :class:`Segment` (what one phase does),
:class:`Phase` (a timed entry of a schedule) and :class:`PTPPlan`.
"""

from __future__ import annotations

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
        if isinstance(self.reference, Quintic):
            ref = {"type": "quintic", "t0": self.reference.t0,
                   "duration": self.reference.duration, "start": self.reference.y0.tolist(),
                   "target": self.reference.y1.tolist(), "end_velocity":
                   self.reference.v1.tolist()}
        elif isinstance(self.reference, tuple):
            ref = {"type": str(self.reference[0]), "value": float(self.reference[1]),
                   "duration": float(self.reference[2])}
        return {"kind": self.kind, "t_start": self.t_start, "t_end": self.t_end,
                "locked": list(self.locked), "controlled": list(self.controlled),
                "reference": ref}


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


