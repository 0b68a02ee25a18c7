"""The parameter record: a controller as the compiled kernels take it, one float64 array F
and one int64 array I, whose layout is generated here from one field table.

    F = | P (n, 8) | g (2) | threshold | damping | tau_max (r) | kp | kv | ki | zlim (r each) |
        | R (m) | y_d | yd_d | ydd_d | z (r each) | t_prev | saturated | mu | jscale (r) |
        | PP (n, 8) | gp (2) | EJ (n, N_EJ) | EA (r, N_EA) | valpha | jitter |
    I = | n | r | policy | ref_kind | feedforward | status | vmode | delay | has_force |
        | start of every F field (NF + 1) | start of every int array (NA + 1) |
        | kinds (r) | idx (r) | active (r) | passive (n - r) |

n joints, r motors (= controlled coordinates), m floats of the packed reference
(kernels.reference). The effect fields (PP ... jitter: the plant's table and the hardware
effects of kernels.hw) have length 0 in a record made without effects. Each field is declared
once below (:func:`_float`, :func:`_scalar`, :func:`_ints`) with its length as a function of
(n, r, m, effects); its slot number is its place in the declarations and its offset is
computed by :func:`layout` (no hand-kept offsets), stored in I so that one compiled kernel
serves every n and r. The kernels read the fields with :func:`fview` (a float field, a view),
:func:`fval` (a float scalar) and :func:`iview` (an int array); Python with :class:`Layout`.

The record holds the controller's memory too (z, t_prev, saturated, the reference's y_d,
yd_d, ydd_d and the last mu): a stepper or a rollout owns its record (one per thread).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)

#: (name, (per joint, per motor, constant, per reference float), effects only) of every F field
FLOAT_FIELDS: list[tuple[str, tuple[int, int, int, int], bool]] = []
#: names of the int scalars at the head of I
INT_SCALARS: list[str] = []
#: (name, (per joint, per motor)) of every int array at the tail of I
INT_ARRAYS: list[tuple[str, tuple[int, int]]] = []


def _float(name: str, n: int = 0, r: int = 0, c: int = 0, m: int = 0,
           effects: bool = False) -> int:
    """Declare the next F field (length n * joints + r * motors + c + m * reference floats,
    0 without effects if ``effects``); returns its slot."""
    FLOAT_FIELDS.append((name, (n, r, c, m), effects))
    return len(FLOAT_FIELDS) - 1


def _scalar(name: str) -> int:
    """Declare the next int scalar of I's head; returns its index in I."""
    INT_SCALARS.append(name)
    return len(INT_SCALARS) - 1


def _ints(name: str, n: int = 0, r: int = 0) -> int:
    """Declare the next int array (length n * joints + r * motors); returns its slot."""
    INT_ARRAYS.append((name, (n, r)))
    return len(INT_ARRAYS) - 1


# -- the field table -----------------------------------------------------------------------
# int scalars (I[k])
I_N = _scalar("n")
I_R = _scalar("r")
I_POLICY = _scalar("policy")            # SingularityPolicy.code
I_REF = _scalar("ref_kind")             # kernels.reference REF_*
I_FF = _scalar("feedforward")           # 1: ydd_d feeds forward
I_STATUS = _scalar("status")            # the last step's status (FastPlanarStep)
I_VMODE = _scalar("vmode")              # velocity estimator (kernels.hw V_*)
I_DELAY = _scalar("delay")              # computation delay, control periods
I_FORCE = _scalar("has_force")          # 1: a tip force acts (kernels.hw)
# float fields (slots)
F_P = _float("P", n=8)                  # the model arm's table (n, 8), kernels.planar
F_G = _float("g", c=2)                  # gravity (2,)
F_THRESHOLD = _float("threshold", c=1)  # the policy's |mu| threshold
F_DAMPING = _float("damping", c=1)      # the policy's damping
F_TMAX = _float("tau_max", r=1)         # motor torque limits (r,)
F_KP = _float("kp", r=1)
F_KV = _float("kv", r=1)
F_KI = _float("ki", r=1)
F_ZLIM = _float("zlim", r=1)            # |z| bound of the anti-windup clamp
F_R = _float("R", m=1)                  # the packed reference (kernels.reference)
F_YD = _float("y_d", r=1)               # y_d, yd_d, ydd_d: 3 r consecutive floats
F_YDD_D0 = _float("yd_d", r=1)
F_YDDD = _float("ydd_d", r=1)
F_Z = _float("z", r=1)                  # the PID integral
F_TPREV = _float("t_prev", c=1)
F_SAT = _float("saturated", c=1)        # 1.0: the anti-windup flag is set
F_MU = _float("mu", c=1)                # the measure of the last step
F_JS = _float("jscale", r=1)            # the measure's row scales
F_PP = _float("PP", n=8, effects=True)  # the plant's table (n, 8) (model error)
F_GP = _float("gp", c=2, effects=True)  # the plant's gravity
F_EJ = _float("EJ", n=16, effects=True)  # joint effect table (n, N_EJ), kernels.hw
F_EA = _float("EA", r=7, effects=True)  # actuator effect table (r, N_EA), kernels.hw
F_VALPHA = _float("valpha", c=1, effects=True)  # the difference estimator's filter pole
F_JITTER = _float("jitter", c=1, effects=True)  # the input's jitter, s
# int arrays (slots)
A_KINDS = _ints("kinds", r=1)           # coordinate kinds (kernels.planar)
A_IDX = _ints("idx", r=1)               # their joint indices
A_ACTIVE = _ints("active", r=1)
A_PASSIVE = _ints("passive", n=1, r=-1)

#: number of F fields, int scalars, int arrays
NF, NS, NA = len(FLOAT_FIELDS), len(INT_SCALARS), len(INT_ARRAYS)
#: I index of the first F field's start (NF + 1 starts: the last one is F's length)
I_FOFF = NS
#: I index of the first int array's start (NA + 1 starts: the last one is I's length)
I_AOFF = NS + NF + 1


@njit(cache=True, inline="always")
def fview(F, I, k):
    """F field k (a view: P, PP, EJ, EA flat; reshape them)."""
    return F[I[I_FOFF + k]:I[I_FOFF + k + 1]]


@njit(cache=True, inline="always")
def fval(F, I, k):
    """The float scalar of F field k."""
    return F[I[I_FOFF + k]]


@njit(cache=True, inline="always")
def fstart(I, k):
    """Where F field k starts in F."""
    return I[I_FOFF + k]


@njit(cache=True, inline="always")
def iview(I, k):
    """Int array k (a view)."""
    return I[I[I_AOFF + k]:I[I_AOFF + k + 1]]


class Layout(NamedTuple):
    """Offsets of one record: fstart (NF + 1,) and istart (NA + 1,) as in I (module doc)."""

    n: int
    r: int
    m: int
    effects: bool
    fstart: np.ndarray
    istart: np.ndarray

    def fslice(self, name: str) -> slice:
        k = FLOAT_SLOT[name]
        return slice(int(self.fstart[k]), int(self.fstart[k + 1]))

    def islice(self, name: str) -> slice:
        k = INT_SLOT[name]
        return slice(int(self.istart[k]), int(self.istart[k + 1]))


FLOAT_SLOT = {name: k for k, (name, _, _) in enumerate(FLOAT_FIELDS)}
INT_SLOT = {name: k for k, (name, _) in enumerate(INT_ARRAYS)}
SCALAR_INDEX = {name: k for k, name in enumerate(INT_SCALARS)}


def layout(n: int, r: int, m: int, effects: bool = False) -> Layout:
    """The offsets of the record of n joints, r motors, m reference floats (module doc)."""
    lens = [0 if (eff and not effects) else a * n + b * r + c + d * m
            for _, (a, b, c, d), eff in FLOAT_FIELDS]
    fstart = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
    ilens = [a * n + b * r for _, (a, b) in INT_ARRAYS]
    istart = (I_AOFF + NA + 1 + np.concatenate([[0], np.cumsum(ilens)])).astype(np.int64)
    return Layout(n, r, m, bool(effects), fstart, istart)


class Record:
    """One record (F, I) of :func:`layout` with named access: ``rec["kp"]`` is the view of
    F's field (or of I's int array), ``rec.set(name, value)`` fills it, ``rec.scalar(name,
    value)`` sets an int scalar. :meth:`copy` makes an independent record (the kernels write
    the memory fields)."""

    __slots__ = ("F", "I", "lay")

    def __init__(self, lay: Layout, F: np.ndarray | None = None, I: np.ndarray | None = None):
        self.lay = lay
        if F is None or I is None:
            F = np.zeros(int(lay.fstart[-1]))
            I = np.zeros(int(lay.istart[-1]), np.int64)
            I[I_N], I[I_R] = lay.n, lay.r
            I[I_FOFF:I_FOFF + NF + 1] = lay.fstart
            I[I_AOFF:I_AOFF + NA + 1] = lay.istart
        self.F, self.I = F, I

    def __getitem__(self, name: str) -> np.ndarray:
        if name in FLOAT_SLOT:
            return self.F[self.lay.fslice(name)]
        return self.I[self.lay.islice(name)]

    def set(self, name: str, value) -> None:
        self[name][...] = np.ravel(value)

    def scalar(self, name: str, value: int) -> None:
        self.I[SCALAR_INDEX[name]] = value

    def copy(self) -> Record:
        return Record(self.lay, self.F.copy(), self.I.copy())


__all__ = ["A_ACTIVE", "A_IDX", "A_KINDS", "A_PASSIVE", "FLOAT_FIELDS", "FLOAT_SLOT",
           "INT_ARRAYS", "INT_SCALARS", "INT_SLOT", "Layout", "NA", "NF", "NS", "Record",
           "SCALAR_INDEX", "control_views", "effect_views", "fstart", "fval", "fview", "iview",
           "layout"]


@njit(cache=True, inline="always")
def control_views(F, I):
    """The control period's arguments in the record (F, I): (P (n, 8), g, kinds, idx,
    active, passive, jscale, policy, threshold, damping, tau_max, kp, kv, ki, zlim,
    feedforward, ref_kind, R, yref (3, r): y_d, yd_d, ydd_d, z), views and scalars."""
    n = I[I_N]
    r = I[I_R]
    P = fview(F, I, F_P).reshape((n, 8))
    o = fstart(I, F_YD)
    yref = F[o:o + 3 * r].reshape((3, r))
    return (P, fview(F, I, F_G), iview(I, A_KINDS), iview(I, A_IDX), iview(I, A_ACTIVE),
            iview(I, A_PASSIVE), fview(F, I, F_JS), I[I_POLICY], fval(F, I, F_THRESHOLD),
            fval(F, I, F_DAMPING), fview(F, I, F_TMAX), fview(F, I, F_KP), fview(F, I, F_KV),
            fview(F, I, F_KI), fview(F, I, F_ZLIM), I[I_FF] != 0, I[I_REF], fview(F, I, F_R),
            yref, fview(F, I, F_Z))


@njit(cache=True, inline="always")
def effect_views(F, I):
    """The effect fields of a record made with effects: (PP (n, 8), gp, EJ (n, 16), EA (r, 7),
    vmode, valpha, delay, jitter, has_force)."""
    n = I[I_N]
    r = I[I_R]
    return (fview(F, I, F_PP).reshape((n, 8)), fview(F, I, F_GP),
            fview(F, I, F_EJ).reshape((n, 16)), fview(F, I, F_EA).reshape((r, 7)),
            I[I_VMODE], fval(F, I, F_VALPHA), I[I_DELAY], fval(F, I, F_JITTER),
            I[I_FORCE] != 0)
