"""The symbolic model of every supported arm, in CasADi SX (docs/codegen.md).

    M(q) qdd + b(q, qd) = S_a^T tau                             (docs/method.md eq 1)

:func:`symbolic_arm` builds, from a loaded arm's own parameters (the packed table of a
:class:`~passivearm.model.PlanarArm`, the joint placements, axes and inertias Pinocchio read
from a URDF, or the bodies MuJoCo compiled from an MJCF), the expressions

    M (n, n), b (n,)                     inertia and bias (Coriolis, gravity, friction)
    p_f (3,), J_f (3, n), Jdot_f qd (3,)  position of any frame, its Jacobian, Jdot qd
    y, J_y, Jdot_y qd                    any set of operational coordinates of the arm

as functions of the symbols q (n,) and qd (n,); :func:`arm_dynamics` (module
:mod:`~passivearm.model.symbolic.linearise`) the brake-constrained plant xdot = f(x, u), its
RK4 map and their Jacobians by automatic differentiation. They are one source for straight-line
code: :mod:`passivearm.model.symbolic.emit` turns a CasADi function of them into C
(:mod:`passivearm.codegen`) or Python for numba. Tests pin them to the closed form, to
Pinocchio and to MuJoCo at random states (tests/model/test_symbolic.py).

CasADi is an optional dependency (``pip install 'passivearm[codegen]'``); importing this
package without it raises :class:`~passivearm.errors.MissingDependencyError`, one line that
names the extra.
"""

from __future__ import annotations

from passivearm._optional import require

require("casadi", "codegen", "the symbolic model (passivearm.model.symbolic)")

from passivearm.model.symbolic.linearise import ArmDynamics, arm_dynamics  # noqa: E402
from passivearm.model.symbolic.model import SymbolicArm, symbolic_arm  # noqa: E402

__all__ = ["ArmDynamics", "SymbolicArm", "arm_dynamics", "symbolic_arm"]
