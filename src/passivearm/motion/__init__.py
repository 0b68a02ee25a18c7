"""The motion layer: tasks a user can give the arm, built on the coupling law.

* :mod:`passivearm.motion.ptp` -- point-to-point with brakes: plan (:func:`plan_ptp`) and
  execute (:class:`PTPController`) alternating brake-released coupling phases and
  brake-locked phases; :func:`goto` runs it in the simulator.
* :mod:`passivearm.motion.switching` -- a supervisor that switches the controlled
  coordinate on the singularity measure (docs/method.md section 5).
* :mod:`passivearm.motion.reference` -- references planned from the measured state.
"""

from passivearm.motion.examples import ptp_example
from passivearm.motion.ptp import (
    NotAtRestError,
    Phase,
    PTPController,
    PTPMemory,
    PTPOptions,
    PTPPlan,
    Segment,
    active_goal,
    plan_ptp,
)
from passivearm.motion.reference import Quintic
from passivearm.motion.run import PTPRun, goto

__all__ = ["NotAtRestError", "PTPController", "PTPMemory", "PTPOptions", "PTPPlan", "PTPRun",
           "Phase", "Quintic", "Segment", "active_goal", "goto", "plan_ptp", "ptp_example"]
