"""The compiled layer: every numba kernel of passivearm, one algorithm per module.

=============  ===============================================================================
cache          numba cache directory keyed by these sources; ``copy_with_globals``
linalg         the pivoted elimination: solve in place, determinant
planar         planar arms: trig, M and b, tip, operational coordinates, inverse kinematics
scratch        workspace layouts (control step, RK4, FastPlanarStep's packed vectors)
law            the stacked coupling law (eq 8) and the singularity measure
pid            eq (9) and its anti-windup bound
reference      Step, Ramp, ConstantVelocity evaluated in place
control        one control period: reference, eq (9), law (compositions only)
limits         the motors' torque limits: the clip and the saturation flag
metrics        a rollout's metrics: default band, per-sample tracking, the METRICS row
dynamics       constrained dynamics with brakes, brake impact, RK4
rollout        closed-loop rollouts, one and batched (n at run time)
hw             the rollout under hardware effects and model error (its plant, stick-slip)
friction       the friction torques (Coulomb with tanh smoothing, Stribeck)
batch          the measure and the law over arrays of states and grids
frames         URDF/MJCF arms: engine arrays to M, b and frame coordinates
=============  ===============================================================================

This package imports nothing of passivearm but :mod:`passivearm.errors` (checked by the
import-linter contract in pyproject.toml); the readable modules (model, coords, control, sim,
analysis) import it and re-export the kernels under their historical names.
"""

from passivearm.kernels import cache  # noqa: F401  (configures numba's cache first)
