"""The motion layer: tasks a user can give the arm, built on the coupling law.

* :mod:`passivearm.motion.ptp` -- point-to-point with brakes: plan (:func:`plan_ptp`) and
  execute (:class:`PTPController`) alternating brake-released coupling phases and
  brake-locked phases; :func:`goto` runs it in the simulator.
* :mod:`passivearm.motion.chain_goto` -- the same for URDF and MJCF arms (goals a frame
  position or pose or a joint configuration, :mod:`passivearm.motion.chain_ik`), checked
  before moving and run on MuJoCo (:func:`goto` dispatches, :func:`goto_chain`).
* :mod:`passivearm.motion.switching` -- a supervisor that switches the controlled
  coordinate on the singularity measure (docs/method.md section 5).
* :mod:`passivearm.motion.reference` -- references planned from the measured state.
"""

from passivearm.motion.chain_goto import ChainOptions, ChainPlan, plan_chain_goto
from passivearm.motion.chain_ik import ChainGoal
from passivearm.motion.chain_run import ChainGotoRun, goto_chain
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

__all__ = ["ChainGoal", "ChainGotoRun", "ChainOptions", "ChainPlan", "NotAtRestError",
           "PTPController", "PTPMemory", "PTPOptions", "PTPPlan", "PTPRun", "Phase", "Quintic",
           "Segment", "active_goal", "goto", "goto_chain", "plan_chain_goto", "plan_ptp",
           "ptp_example"]
