"""Checks of the values that cross the Python API into the compiled kernels.

Every array and number a user hands to passivearm is converted here, once, at the boundary:
to float64 of the expected shape, finite unless said otherwise. A wrong type or shape raises
:class:`~passivearm.errors.InputError`, a NaN or infinity
:class:`~passivearm.errors.NonFiniteError`, each with one line naming the argument. Kernels
then never read or write past the end of an array and never see a NaN they did not make.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from passivearm.errors import ConfigError, InputError, NonFiniteError

#: numpy's one native float64 descriptor: ``a.dtype is F64`` is the fast paths' dtype test.
#: Their finiteness test, ``math.isfinite(sum(a.tolist()))`` (a finite sum proves every entry
#: finite; else the full check runs), is written inline: a helper's call cost 160 ns of it.
F64 = np.dtype(np.float64)


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def real_array(name: str, value, shape: tuple | None = None, *, finite: bool = True,
               allow_scalar: bool = False) -> np.ndarray:
    """``value`` as a float64 array; :class:`InputError` if it is not real numbers (strings,
    None, complex, booleans mixed with objects) or does not have ``shape``; with
    ``allow_scalar`` a single number is broadcast to ``shape``. :class:`NonFiniteError` if
    ``finite`` and an entry is NaN or infinite."""
    if (type(value) is np.ndarray and value.dtype is F64 and value.ndim == 1
            and value.shape[0] <= 16 and (shape is None or value.shape == shape)
            and (not finite or math.isfinite(sum(value.tolist())))):
        return value  # the common case: a small native float64 vector (a finite sum proves
        # every entry finite; else the checks below say what is wrong)
    if value is None or isinstance(value, (str, bytes)):
        raise InputError(f"{name} = {_show(value)} must be numbers"
                         + (f" of shape {shape}" if shape is not None else ""))
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} = {_show(value)} is not an array of numbers: {e}") from None
    if arr.dtype.kind == "c":
        raise InputError(f"{name} = {_show(value)} is complex; give real numbers")
    if arr.dtype.kind not in "fiub":
        try:
            arr = arr.astype(float)
        except (TypeError, ValueError):
            raise InputError(f"{name} = {_show(value)} must be real numbers") from None
    arr = np.asarray(arr, dtype=np.float64)
    if shape is not None and arr.shape != tuple(shape):
        if allow_scalar and arr.size == 1:
            arr = np.full(shape, float(arr.reshape(-1)[0]))
        else:
            raise InputError(f"{name} has shape {arr.shape}; it must have shape {tuple(shape)}")
    if finite and not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} is not finite: {_show(arr.tolist())}")
    return arr


def real_number(name: str, value, *, finite: bool = True, positive: bool = False,
                nonneg: bool = False, allow_nan: bool = False) -> float:
    """``value`` as a float; :class:`InputError` for strings, booleans, None, complex or
    arrays with more than one entry; :class:`NonFiniteError` if ``finite`` and it is NaN or
    infinite (NaN passes with ``allow_nan``); :class:`ConfigError` if the sign is wrong."""
    if type(value) is float:  # the common case, without the checks of other types
        v = value
    else:
        v = _to_float(name, value)
    if finite and not math.isfinite(v) and not (allow_nan and math.isnan(v)):
        raise NonFiniteError(f"{name} = {v} must be finite")
    if positive and not v > 0:
        raise ConfigError(f"{name} = {v:g} must be > 0")
    if nonneg and v < 0:
        raise ConfigError(f"{name} = {v:g} must be >= 0")
    return v


def _to_float(name: str, value) -> float:
    """real_number's conversion of anything but a float."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.ndarray)):
        raise InputError(f"{name} = {_show(value)} must be a real number")
    if isinstance(value, np.ndarray):
        if value.size != 1 or value.dtype.kind not in "fiu":
            raise InputError(f"{name} = {_show(value)} must be a single real number")
        value = value.reshape(-1)[0]
    try:
        return float(value)
    except (OverflowError, ValueError):
        raise ConfigError(f"{name} = {_show(value)} is too large for a float") from None


def bool_mask(name: str, value, n: int) -> np.ndarray:
    """A (n,) bool array from ``value`` (None for all False); :class:`InputError` for any
    other shape or for entries that are not booleans or 0/1."""
    if value is None:
        return np.zeros(n, np.bool_)
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} = {_show(value)} must be {n} booleans") from None
    if arr.shape != (n,):
        raise InputError(f"{name} has shape {arr.shape}; it must be {n} booleans (one per "
                         "joint)")
    if arr.dtype == np.bool_:
        return arr
    if arr.dtype.kind in "iuf" and np.all((arr == 0) | (arr == 1)):
        return arr.astype(np.bool_)
    raise InputError(f"{name} = {_show(value)} must be {n} booleans (one per joint)")


def name_list(name: str, value) -> list:
    """A list of names (a single name is a list of one); :class:`InputError` for None or a
    value that is not names."""
    if isinstance(value, (str, int, np.integer)) and not isinstance(value, bool):
        return [value]
    if value is None:
        raise InputError(f"{name} = None: give a list of names, e.g. ['y']")
    try:
        items = list(value)
    except TypeError:
        raise InputError(f"{name} = {_show(value)} must be a list of names") from None
    if any(isinstance(x, bool) or not isinstance(x, (str, int, np.integer)) for x in items):
        raise InputError(f"{name} = {_show(value)} must be a list of names")
    return items


def check_reference_output(out, r: int, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A reference's ``(y_d, yd_d, ydd_d)`` at time t checked: three real finite arrays of
    shape (r,) (a single number counts for r = 1). :class:`InputError` for another shape or
    type, :class:`NonFiniteError` for NaN or infinity (the message names the time)."""
    try:
        parts = tuple(out)
    except TypeError:
        raise InputError(f"the reference returned {type(out).__name__} at t={t:g} s; it must"
                         " return (y_d, yd_d, ydd_d)") from None
    if len(parts) != 3:
        raise InputError(f"the reference returned {len(parts)} values at t={t:g} s; it must "
                         "return three: (y_d, yd_d, ydd_d)")
    y, yd, ydd = (real_array(f"reference {k} at t={t:g} s", v, (r,), allow_scalar=(r == 1))
                  for k, v in zip(("y_d", "yd_d", "ydd_d"), parts, strict=True))
    return y, yd, ydd


__all__ = ["F64", "bool_mask", "check_reference_output", "name_list", "real_array", "real_number"]
