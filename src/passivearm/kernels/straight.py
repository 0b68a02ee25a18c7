"""The closed-loop rollouts on the generated straight-line kernels (kernels/generated).

``generated.planar.rollout_loop_n<n>r<r>`` is the loop of :mod:`passivearm.kernels.rollout`
(``planar_rollout_loop``, behind the entry that unpacks the parameter record once) for n
joints and r controlled coordinates, generated from the same templates as the control period
(``control_step_n<n>r<r>``) and the RK4 step (``_rk4s_n<n>``, behind ``rk4_first_n<n>``), with
the state, the torques and the control period's outputs held as scalars; the loop's state
between calls and its metrics are the readable loop's (``loop_state_in``, ``loop_state_out``,
``track_sample``). M and b need only the sines and cosines of the relative angles, the
stacked law and the brake-constrained dynamics are solved in closed form, and every case the
straight-line law does not take (|mu| below the threshold, a torque beyond the bound) runs the
readable law kernel. The numbers equal the readable path's to rounding
(tests/kernels/test_generated.py: 1e-12).

    fast_rollout_kernel_for(n, r, plain)   one run (planar_rollout_kernel's signature)
    fast_range_kernel_for(n, r, plain)     rollouts lo..hi of a batch (serial)
    fast_batch_kernel_for(n, r, plain)     a batch over the cores (rollout_batch_kernel's
                                           signature)
    call_kernel_for(name, n, r)     law_call_n<n>r<r> / step_call_n<n>r<r> (passivearm.control.
                                    compiled), for n >= 3 on called M, b and tip
    plain_dynamics(P, g)            True if the arm has no gravity and no Coulomb friction
    generated_for(n, kinds)         True if the generated kernels cover (n, coordinate kinds)
    use_generated(n, kinds, flag)   the choice of the fast paths (flag None: where covered)

``plain`` (:func:`plain_dynamics`): copies of the generated kernels whose ``_dyn_n<n>`` is
``_dyn_plain_n<n>`` and whose ``_dynsh_n<n>`` (the RK4 stages') is ``_dynsh_plain_n<n>``
(M and b alone). On an arm without gravity and Coulomb friction these
give the same numbers (the terms they skip add nothing there) for less: the test of gravity
and friction is made once per run instead of in every RK4 stage.

``call_kernel_for`` for n >= 3: the entry points called from Python (the law and the
control step, four per n) each inlined a copy of M, b and the tip (300-450 generated lines
at n = 3), which numba typed again in each: 9-16 s of compilation apiece. Their copies here
call ``_dyn_n<n>`` and ``_tip_n<n>`` compiled once (the same operations, the same numbers);
n = 2 keeps them inlined (its single calls are held to 0.5 us).
"""

from __future__ import annotations

from typing import Any

from numba import njit, prange

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.errors import ConfigError
from passivearm.kernels import rollout as _ro
from passivearm.kernels.cache import called, copy_with_globals
from passivearm.kernels.generated import planar as _gen
from passivearm.kernels.planar import JOINT, LINK, TIP_X, TIP_Y

#: joint counts with generated kernels
GENERATED_N = (2, 3)
#: coordinate kinds the generated control period evaluates
GENERATED_KINDS = (TIP_X, TIP_Y, JOINT, LINK)

_ROLLOUT: dict[tuple[int, int, bool], Any] = {}
_RANGE: dict[tuple[int, int, bool], Any] = {}
_BATCH: dict[tuple[int, int, bool], Any] = {}


def generated_for(n: int, kinds) -> bool:
    """True if the generated kernels cover n joints and these coordinate kinds."""
    return n in GENERATED_N and all(int(k) in GENERATED_KINDS for k in kinds)


def use_generated(n: int, kinds, generated: bool | None = None) -> bool:
    """Whether a fast path runs the generated kernels: where they cover (n, kinds), unless
    ``generated`` is False; :class:`~passivearm.errors.ConfigError` if it is True and they
    do not cover them."""
    covered = generated_for(n, kinds)
    if generated and not covered:
        raise ConfigError("the generated kernels cover planar arms with 2 or 3 joints and tip "
                          "x/y, joint or link-angle coordinates; pass generated=None or False")
    return covered and generated is not False


def plain_dynamics(P, g) -> bool:
    """True if the packed arm (P (n, 8), g (2,)) has no gravity and no Coulomb friction,
    so that its RK4 may run on M and b alone (module doc)."""
    return not (g[0] != 0.0 or g[1] != 0.0 or bool((P[:, 6] != 0.0).any()))


def _tag(n: int, r: int, plain: bool) -> str:
    return f"n{n}r{r}" + ("_plain" if plain else "")


_PLAIN: dict[str, Any] = {}
_CALLS: dict[tuple[str, int, int], Any] = {}
_PIECES: dict[str, Any] = {}


def _called_piece(name: str):
    """The generated ``inline="always"`` kernel ``name`` as a called function, compiled once
    (kernels.cache.called, with the generated module's error model)."""
    k = _PIECES.get(name)
    if k is None:
        k = _PIECES[name] = called(getattr(_gen, name), f"{name}_called", error_model="numpy")
    return k


def call_kernel_for(name: str, n: int, r: int):
    """``law_call_n<n>r<r>`` (name "law") or ``step_call_n<n>r<r>`` (name "step"): the
    generated module's for n = 2, for n >= 3 its copy on called M, b and tip (module doc)."""
    fn = getattr(_gen, f"{name}_call_n{n}r{r}")
    if n < 3:
        return fn
    k = _CALLS.get((name, n, r))
    if k is None:
        inner = f"law_n{n}r{r}" if name == "law" else f"control_step_n{n}r{r}"
        body = njit(cache=True, _nrt=False, error_model="numpy", inline="always")(
            copy_with_globals(getattr(_gen, inner).py_func, f"{inner}_on_calls",
                              **{f"_dyn_n{n}": _called_piece(f"_dyn_n{n}"),
                                 f"_tip_n{n}": _called_piece(f"_tip_n{n}")}))
        k = _CALLS[(name, n, r)] = njit(cache=True, _nrt=False, error_model="numpy")(
            copy_with_globals(fn.py_func, f"{name}_call_n{n}r{r}_on_calls", **{inner: body}))
    return k


def _generated(name: str, n: int, plain: bool, inline: bool = True):
    """The generated kernel ``name`` (of n joints), or its copy on ``_dyn_plain_n<n>`` (and
    on the plain copies of ``_rk4s_n<n>`` and ``_rk4s_more_n<n>`` where it calls them),
    inlined into its callers as the generated kernels are unless ``inline`` is False (the
    loops)."""
    fn = getattr(_gen, name)
    if not plain:
        return fn
    k = _PLAIN.get(name)
    if k is None:
        over = {f"_dyn_n{n}": getattr(_gen, f"_dyn_plain_n{n}"),
                f"_dynsh_n{n}": getattr(_gen, f"_dynsh_plain_n{n}")}
        if f"_rk4s_n{n}" in fn.py_func.__code__.co_names:
            over[f"_rk4s_n{n}"] = _generated(f"_rk4s_n{n}", n, True)
        if f"_rk4s_more_n{n}" in fn.py_func.__code__.co_names:  # called, not inlined
            over[f"_rk4s_more_n{n}"] = _generated(f"_rk4s_more_n{n}", n, True, inline=False)
        flags = {"inline": "always"} if inline else {}
        k = _PLAIN[name] = njit(cache=True, _nrt=False, error_model="numpy", **flags)(
            copy_with_globals(fn.py_func, f"{name}_plain", **over))
    return k


def fast_rollout_kernel_for(n: int, r: int, plain: bool = False):
    """planar_rollout_kernel on the generated control period and RK4 of (n, r); ``plain``:
    the RK4 on M and b alone (module doc)."""
    k = _ROLLOUT.get((n, r, plain))
    if k is None:
        name = f"rollout_loop_n{n}r{r}"
        loop = _generated(name, n, True, inline=False) if plain else getattr(_gen, name)
        k = _ROLLOUT[(n, r, plain)] = njit(cache=True, _nrt=False, error_model="numpy")(
            copy_with_globals(_ro._planar_rollout_kernel,
                              f"generated_rollout_{_tag(n, r, plain)}", _ROLLOUT_LOOP=loop))
    return k


def fast_range_kernel_for(n: int, r: int, plain: bool = False):
    """_rollout_range (rollouts lo..hi, serial) on :func:`fast_rollout_kernel_for`."""
    k = _RANGE.get((n, r, plain))
    if k is None:
        k = _RANGE[(n, r, plain)] = njit(cache=True, _nrt=False, error_model="numpy")(
            copy_with_globals(
            _ro._rollout_range_py, f"generated_range_{_tag(n, r, plain)}",
            _ROLLOUT_KERNEL=fast_rollout_kernel_for(n, r, plain)))
    return k


def fast_batch_kernel_for(n: int, r: int, plain: bool = False):
    """rollout_batch_kernel (chunks over the cores) on :func:`fast_range_kernel_for`."""
    k = _BATCH.get((n, r, plain))
    if k is None:
        k = _BATCH[(n, r, plain)] = njit(cache=True, parallel=True, error_model="numpy")(
            copy_with_globals(
            _ro.rollout_batch_kernel_py, f"generated_batch_{_tag(n, r, plain)}",
            _rollout_range=fast_range_kernel_for(n, r, plain)))
    return k


# bound per (n, r) by copy_with_globals (the generated grid rows): declared here for readers
# and type checkers, never assigned in this module
_GRID_ROWS: Any


def _grid_kernel_py(P, kinds, idx, passive, locked, jscale, q1, s1, c1, q2, qrest, out, nch):
    """out[j, i] = mu(q1[i], q2[j], *qrest), rows of q2 split into nch chunks."""
    m = q2.shape[0]
    for c in prange(nch):
        _GRID_ROWS(P, kinds, idx, passive, locked, jscale, q1, s1, c1, q2,  # noqa: F821
                   qrest, out, c * m // nch, (c + 1) * m // nch)


_GRID: dict[tuple[int, int], tuple[Any, Any]] = {}


def fast_grid_kernels_for(n: int, r: int):
    """(rows kernel, parallel kernel) of the joint grid on the generated
    ``grid_rows_n<n>r<r>``: rows(P, kinds, idx, passive, locked, jscale, q1, sin q1, cos q1,
    q2, qrest, out, j0, j1) and par(..., out, nchunks)."""
    k = _GRID.get((n, r))
    if k is None:
        rows = getattr(_gen, f"grid_rows_n{n}r{r}")
        par = njit(cache=True, parallel=True, error_model="numpy")(copy_with_globals(
            _grid_kernel_py, f"generated_grid_n{n}r{r}", _GRID_ROWS=rows))
        k = _GRID[(n, r)] = (rows, par)
    return k
