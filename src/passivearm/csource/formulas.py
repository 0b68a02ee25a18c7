"""The formulas the exported C shares with the compiled Python paths, as C translated from
the numba kernels' own source (:mod:`passivearm.csource.pyc`), with their C signatures:

    k_pid_kernel        docs/method.md eq (9) with its anti-windup clamp
                        (passivearm.kernels.pid: pid_kernel, pid_advance, pid_component)
    k_reference_kernel  the Step, Ramp and ConstantVelocity references
                        (passivearm.kernels.reference.reference_kernel)
    k_clip_value        the clip of a torque to its limit (passivearm.kernels.limits)
    k_torque_bound_n    the stated torque bound (passivearm.kernels.law)
    k_active_torques_n  tau = M_a qdd + b_a and whether one is beyond its bound
    k_eliminate_n       the pivoted elimination (passivearm.kernels.linalg), its solve
    k_build_stacked_n   the row-scaled stacked matrix [M_p; J_y] and its right-hand side
    k_damped_solve_n    damped least squares on the scaled rows
    k_coupling_law_kernel_n  the stacked law (docs/method.md eq 8) with the singularity
                        policies, the torque bound and the saturation
                        (passivearm.kernels.law)
    k_regular_law_n     the law's regular case on the rows before their scaling
                        (passivearm.kernels.law.regular_law_n; arms of up to 3 joints,
                        its solve bound to the template's closed_solve: :func:`regular_c`,
                        the ``$REGULAR`` part of law.c)

In the C, ``N``, ``R``, ``NP`` (joints, motors, passive joints), ``NREF`` (the packed
reference's length) and ``TINY`` (the damping floor, 1e-300, in float 1e-37) are macros;
``pa_real`` is the export's precision. The templates (``c/step.c``, ``c/law.c``) call these
functions; the text is the ``$SHARED`` part of the source.
"""

from __future__ import annotations

from passivearm.csource.pyc import Arr, Const, Kernel, translate


def kernels() -> list[Kernel]:
    """The translated kernels and their C signatures, callees first (module doc)."""
    from passivearm.kernels.law import (
        active_torques_n,
        build_stacked_n,
        coupling_law_kernel_n,
        damped_solve_n,
        torque_bound_n,
    )
    from passivearm.kernels.limits import clip_value
    from passivearm.kernels.linalg import eliminate_n, solve_inplace_n
    from passivearm.kernels.pid import pid_advance, pid_component, pid_kernel
    from passivearm.kernels.reference import reference_kernel

    gain = Arr("real", "R", const=True)
    vin, vout = Arr("real", "R", const=True), Arr("real", "R")
    M = Arr("real", "N", cols="N", const=True)  # flat, row-major
    sq = Arr("real", "N", cols="N", layout="c")  # pa_real A[N][N]
    vec_n, vin_n = Arr("real", "N"), Arr("real", "N", const=True)
    Jy = Arr("real", "R", cols="N", const=True)
    idx_a, idx_p = Arr("int", "R", const=True), Arr("int", "NP", const=True)
    locked = Arr("bool", "N", const=True)
    return [
        Kernel(pid_advance, dict(t="double", t_prev="double", saturated="bool"),
               ("double", "bool")),
        Kernel(pid_component, dict(kp="real", kv="real", ki="real", zlim="real", dt="double",
                                   advance="bool", y_d="real", yd_d="real", ydd_d="real",
                                   y="real", yd="real", z="real"), ("real", "real")),
        Kernel(pid_kernel, dict(kp=gain, kv=gain, ki=gain, zlim=gain, t="double", y_d=vin,
                                yd_d=vin, ydd_d=vin, y=vin, yd=vin, z=vout, t_prev="double",
                                saturated="bool", ydd=vout)),
        Kernel(reference_kernel, dict(kind="int", R=Arr("double", "NREF", const=True),
                                      t="double", y_d=vout, yd_d=vout, ydd_d=vout)),
        Kernel(clip_value, dict(t="real", m="real"), "real"),
        Kernel(torque_bound_n, dict(n=Const("N"), M=M, tau_max=gain, i="int"), "real"),
        Kernel(active_torques_n, dict(n=Const("N"), M=M, b=Arr("real", "N", const=True),
                                      active=Arr("int", "R", const=True), tau_max=gain,
                                      qdd=Arr("real", "N", const=True), tau=vout), "bool"),
        Kernel(eliminate_n, dict(n=Const("N"), A=sq, x=vec_n, with_x=Const("1", "bool")),
               "real"),
        Kernel(solve_inplace_n, dict(n=Const("N"), A=sq, x=vec_n), "real"),
        Kernel(build_stacked_n, dict(n=Const("N"), M=M, b=vin_n, Jy=Jy, ay=vin, ydd=vin,
                                     passive=idx_p, locked=locked, jscale=gain, A=sq,
                                     rhs=vec_n, with_rhs=Const("1", "bool"))),
        Kernel(damped_solve_n, dict(n=Const("N"), A=sq, rhs=vec_n, lam2="real", A2=sq,
                                    qdd=vec_n)),
        Kernel(coupling_law_kernel_n, dict(
            n=Const("N"), M=M, b=vin_n, Jy=Jy, ay=vin, ydd=vin, active=idx_a, passive=idx_p,
            locked=locked, jscale=gain, policy="int", threshold="real", damping="real",
            tau_max=gain, tau=vout, qdd=vec_n, A=sq, A2=sq, rhs=vec_n), ("real", "int"),
            consts={1e-300: "TINY"}),
    ]


def regular_kernel() -> Kernel:
    """The C signature of the law's regular case (kernels.law.regular_law_n): A flat
    column-major, its solve bound to the template's ``closed_solve`` (law.c: the generated
    closed-form solve, ``${P}_solve``)."""
    from passivearm.kernels.law import regular_law_n
    from passivearm.kernels.linalg import solve_inplace_n

    cols = Arr("real", "N", cols="N", layout="columns")
    vec_n = Arr("real", "N")
    solve = Kernel(solve_inplace_n, dict(n=Const("N"), A=cols, x=vec_n), "real",
                   c_name="closed_solve")
    return Kernel(regular_law_n, dict(
        n=Const("N"), M=Arr("real", "N", cols="N", const=True),
        b=Arr("real", "N", const=True), Jy=Arr("real", "R", cols="N", const=True),
        ay=Arr("real", "R", const=True), ydd=Arr("real", "R", const=True),
        active=Arr("int", "R", const=True), passive=Arr("int", "NP", const=True),
        locked=Arr("bool", "N", const=True), jscale=Arr("real", "R", const=True),
        policy="int", threshold="real", tau_max=Arr("real", "R", const=True),
        tau=Arr("real", "R"), qdd=vec_n, A=cols), ("real", "bool"), calls=(solve,))


def shared_c() -> str:
    """The C of :func:`kernels` (one ``static`` function each)."""
    return translate(kernels())


def regular_c() -> str:
    """The C of :func:`regular_kernel` (``k_regular_law_n``; it calls :func:`kernels`'
    k_active_torques_n and k_clip_value, and the template's closed_solve)."""
    return translate([regular_kernel()], known=kernels())


__all__ = ["kernels", "regular_c", "regular_kernel", "shared_c"]
