"""The actuation and the per-joint parameters of an arm read from a model file: what the
file declares, overridden by the loader's arguments (``load_urdf`` and ``load_mjcf`` share
them; docs/design.md principle 2).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from passivearm._checks import real_array, real_number
from passivearm.errors import (
    ActuationError,
    ConfigError,
    InputError,
    ModelError,
    NonFiniteError,
    UnknownNameError,
)
from passivearm.model.base import Actuation


def per_joint(name: str, value, joint_names: Sequence[str], base: np.ndarray,
              label: str) -> np.ndarray:
    """Apply an override (mapping joint name -> value, or a sequence of n values) to ``base``.

    Returns a new (n,) array; :class:`UnknownNameError` for a name not in ``joint_names``,
    :class:`ModelError` for a negative or non-finite value.
    """
    out = np.array(base, dtype=float)
    if value is None:
        pass
    elif isinstance(value, Mapping):
        for jn, v in value.items():
            if jn not in joint_names:
                raise UnknownNameError(
                    f"{name}: unknown joint {jn!r} in {label}; joints are {list(joint_names)}")
            out[list(joint_names).index(jn)] = real_number(f"{name}[{jn!r}]", v, finite=False)
    else:
        v = real_array(name, value, finite=False)
        if v.size not in (1, out.size):
            raise InputError(f"{name} has {v.size} entries; give one per joint "
                             f"({list(joint_names)}) or a mapping name -> value")
        out = np.array(np.broadcast_to(v.reshape(-1) if v.ndim else v, out.shape))
    if not np.all(np.isfinite(out)):
        raise NonFiniteError(f"{name} must be finite, got {out.tolist()} ({label})")
    if np.any(out < 0):
        raise ModelError(f"{name} must be non-negative, got {out.tolist()} ({label})")
    return out


def resolve_actuation(joint_names: Sequence[str], label: str, *, passive, brakes,
                      torque_limit, file_passive=(), file_brakes=(),
                      file_limits=None) -> Actuation:
    """Actuation from joint names: arguments override what the file declares.

    ``passive``/``brakes``: sequences of joint names or indices, or None for the file's
    declaration. Brakes default to the file's brakes that are on passive joints.
    ``torque_limit``: None (no limits), ``"file"`` (``file_limits``, an (n,) array with inf
    where the file sets none, taken at the active joints), a scalar, one value per motor, or
    a mapping joint name -> limit (the other motors unlimited).
    """
    names = list(joint_names)

    def idx(j):
        if isinstance(j, (int, np.integer)):
            if 0 <= int(j) < len(names):
                return int(j)
            raise UnknownNameError(f"joint index {j} out of range 0..{len(names) - 1} ({label})")
        if j not in names:
            raise UnknownNameError(f"unknown joint {j!r} in {label}; joints are {names}")
        return names.index(j)

    if isinstance(passive, str) or isinstance(brakes, str):
        raise ConfigError(f"passive= and brakes= take a list of joint names, e.g. "
                          f"passive=[{(passive or brakes)!r}] ({label})")
    pas = tuple(idx(j) for j in (file_passive if passive is None else passive))
    if brakes is None:
        brk = tuple(idx(j) for j in file_brakes if idx(j) in pas)
    else:
        brk = tuple(idx(j) for j in brakes)
    n = len(names)
    active = [i for i in range(n) if i not in set(pas)]
    if isinstance(torque_limit, str):
        if torque_limit != "file":
            raise ConfigError(f"torque_limit must be a number, one per motor, None or 'file', "
                              f"got {torque_limit!r} ({label})")
        fl = np.full(n, np.inf) if file_limits is None else np.asarray(file_limits, float)
        tl = tuple(float(fl[i]) for i in active)
    elif torque_limit is None:
        tl = ()
    elif isinstance(torque_limit, Mapping):
        lim = np.full(n, np.inf)
        for jn, v in torque_limit.items():
            i = idx(jn)
            if i not in active:
                raise ActuationError(f"torque_limit for {names[i]!r}, a passive joint; limits "
                                     f"are for motors ({label})")
            lim[i] = float(v)
        tl = tuple(float(lim[i]) for i in active)
    else:
        try:
            tl = tuple(np.broadcast_to(np.asarray(torque_limit, float), (len(active),)))
        except ValueError:
            raise ActuationError(
                f"torque_limit has {np.size(torque_limit)} entries; the arm has {len(active)} "
                f"motors ({label})") from None
    return Actuation(n=n, passive=pas, brakes=brk, torque_limit=tl)
