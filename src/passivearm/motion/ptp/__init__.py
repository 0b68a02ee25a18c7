# ruff: noqa: F401  (re-exports: every name motion/ptp.py had stays importable)
"""Point-to-point control with brakes (docs/method.md section 7): plan and execute brake cycles.

An arm with r motors and braked passive joints reaches a tip goal at rest by alternating

* **coupling phases** -- one passive joint j released, the other brakes locked; the law of
  eq (8) (stacked form) drives the controlled coordinate y = q_j (joint-space coupling, or
  ``"r"`` on a 2-link arm) to its goal from rest to rest;
* **locked phases** -- every brake locked; the same law with the locked rows e_p^T qdd = 0 is
  computed torque on the active joints, which go to the angles that put the tip on the goal
  given the passive angles actually reached (this closes the loop on the goal).

Dynamic singularity of the coupling phase. With y = q_j the stacked matrix [M_p; e_j] is
singular where M_ja = 0; on the paper's arm M_21 = m2 L^2 (1/3 + cos(psi)/2), zero where
cos(psi) = -2/3 (|psi| = 131.8 deg, r = 0.245 m), for any phi. ``"r"`` has the same set
(J_r is parallel to e_psi). There, accelerating the motor does not accelerate psi at all:
near the set the torque of eq (8) grows like 1/M_21, and the passive joint's momentum
p_j = M_ja qd_a + M_jj qd_j is nearly conserved, so a rest-to-rest coupling motion cannot
carry psi across (qd_a would have to grow like 1/M_21). The planner never drives a coupling
phase into the band |mu| < ``mu_band``. To cross it, it uses the brake as a momentum source:

1. coupling phase to a launch posture outside the band (|mu| >= ``mu_launch``);
2. **spin** (locked): the motor reaches a velocity omega with q_j held by its brake;
3. **launch** (q_j released, controlled = the active joints, which are always regular since
   det[M_p; S_a] = +-det M_pp): the motor stops within ``stop_time``; the momentum
   p_j = M_ja omega moves into q_j, qd_j ~ M_ja omega / M_jj, and with the motor held still the
   passive row reads M_jj qdd_j = -b_j = 0, so q_j **coasts** at constant speed across the band;
4. past the band the supervisor switches back to y = q_j (re-planning the reference from the
   measured position, velocity and acceleration) and brings it to rest at the goal; a goal
   inside the band is **caught**: the brake locks at the control instant nearest the goal
   (error <= |qd_j| dt / 2).

A start at rest inside the band is left by spinning the motor (the centrifugal term of b_j
unfolds q_j) and braking once outside. After the last locked phase the tip error is checked;
if it exceeds ``tol_tip`` the planner runs again from the state reached (at rest, braked).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from passivearm.control.interface import ControlOutput
from passivearm.control.law import (
    SingularityPolicy,
    build_stacked,
    coupling_law_kernel,
    solve_inplace,
)
from passivearm.control.pid import PIDGains, PIDMemory, pid_acceleration
from passivearm.control.reference import Step
from passivearm.errors import (
    ActuationError,
    ConfigError,
    DynamicSingularityError,
    KinematicSingularityError,
    ModelError,
    NonFiniteError,
    NotAtRestError,
    PlanningError,
    UnreachableError,
)
from passivearm.model.planar import PlanarArm, planar_mass_bias
from passivearm.model.planar_coords import PlanarCoordinates, planar_coords
from passivearm.motion.ptp.executor import (
    PTPController,
    PTPMemory,
)
from passivearm.motion.ptp.options import (
    PTPOptions,
)
from passivearm.motion.ptp.plan import (
    Phase,
    PTPPlan,
    Segment,
)
from passivearm.motion.ptp.planner import (
    TWO_PI,
    _check_arm,
    _check_goal,
    _Coords,
    _couple_plan,
    _couple_time,
    _coupling_ratio,
    _launch_coefficients,
    _mass_bias,
    _measure,
    _names,
    _passive_candidates,
    _passive_measure,
    _scan,
    _speed_scale,
    _two_link_angle,
    _wrap_near,
    active_goal,
    growth_index,
    plan_ptp,
    schedule_of,
    segment_choices,
    segment_locks,
)
from passivearm.motion.reference import Quintic

__all__ = [
    "PTPController", "PTPMemory", "PTPOptions", "PTPPlan", "Phase", "Segment", "active_goal",
    "growth_index", "plan_ptp", "schedule_of", "segment_choices", "segment_locks",
]
