"""Nested result data in one NPZ: the part of the save vocabulary (docs/design.md, "Saving")
that the result types holding more than one run share.

    skeleton, arrays = pack(value, "data")      # skeleton: JSON text, arrays: {key: ndarray}
    value == unpack(skeleton, arrays)           # the same structure, the same numbers

``value`` is any nesting of dicts, lists, tuples, numpy arrays, numbers (NaN and inf kept,
complex numbers too), strings, booleans, None, paths and dataclasses (rebuilt by
:func:`unpack` from the ``types`` it is given; the fields a class derives itself,
``init=False``, are rebuilt by it, not stored); every array is stored as an NPZ member (bit
for bit, no pickle), everything else in the JSON skeleton (floats as their shortest exact
repr). :class:`SavesFields` gives a dataclass ``to_npz`` / ``from_npz`` this way.
Anything else raises :class:`~passivearm.errors.ConfigError` naming where it sits, so a
result is never saved with a part silently dropped.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from passivearm._files import loads_json, malformed
from passivearm.errors import ConfigError
from passivearm.sim.result import atomic_write, read_npz


def pack(value, prefix: str) -> tuple[str, dict[str, np.ndarray]]:
    """(JSON skeleton, {``prefix``__a<k>: array}) of ``value`` (module doc)."""
    arrays: dict[str, np.ndarray] = {}

    def enc(x, where):
        if x is None or isinstance(x, (bool, str)):
            return x
        if isinstance(x, (int, np.integer)) and not isinstance(x, np.bool_):
            return int(x)
        if isinstance(x, np.bool_):
            return bool(x)
        if isinstance(x, (float, np.floating)):
            x = float(x)
            return x if math.isfinite(x) else {"__float__": repr(x)}
        if isinstance(x, (complex, np.complexfloating)):
            return {"__complex__": [enc(x.real, where), enc(x.imag, where)]}
        if dataclasses.is_dataclass(x) and not isinstance(x, type):
            return {"__dataclass__": type(x).__name__,
                    "fields": {f.name: enc(getattr(x, f.name), f"{where}.{f.name}")
                               for f in dataclasses.fields(x)
                               if f.init}}  # init=False fields are derived by the class
        if isinstance(x, np.ndarray):
            if x.dtype == object:
                raise ConfigError(f"cannot save {where}: an array of Python objects; store "
                                  "numbers or strings")
            key = f"{prefix}__a{len(arrays)}"
            arrays[key] = x
            return {"__array__": key}
        if isinstance(x, PurePath):
            return {"__path__": str(x)}
        if isinstance(x, tuple):
            return {"__tuple__": [enc(v, f"{where}[{i}]") for i, v in enumerate(x)]}
        if isinstance(x, list):
            return [enc(v, f"{where}[{i}]") for i, v in enumerate(x)]
        if isinstance(x, dict):
            if all(isinstance(k, str) and not k.startswith("__") for k in x):
                return {k: enc(v, f"{where}[{k!r}]") for k, v in x.items()}
            return {"__items__": [[enc(k, f"{where} key"), enc(v, f"{where}[{k!r}]")]
                                  for k, v in x.items()]}
        raise ConfigError(f"cannot save {where}: a {type(x).__name__} (store dicts, lists, "
                          "tuples, arrays, numbers, strings or paths)")

    return json.dumps(enc(value, prefix), allow_nan=False), arrays


def unpack(skeleton: str, arrays: dict[str, np.ndarray], types=()) -> Any:
    """The value :func:`pack` made ``skeleton`` and ``arrays`` from; ``types``: the
    dataclasses it may hold (ConfigError for another)."""
    known = {t.__name__: t for t in types}

    def dec(x):
        if isinstance(x, list):
            return [dec(v) for v in x]
        if isinstance(x, dict):
            if "__array__" in x:
                return arrays[x["__array__"]]
            if "__float__" in x:
                return float(x["__float__"])
            if "__complex__" in x:
                re, im = (dec(v) for v in x["__complex__"])
                return complex(re, im)
            if "__dataclass__" in x:
                cls = known.get(x["__dataclass__"])
                if cls is None:
                    raise ConfigError(f"the file holds a {x['__dataclass__']}, which this reader "
                                      "does not expect; read it with the class that wrote it")
                return cls(**{k: dec(v) for k, v in x["fields"].items()})
            if "__path__" in x:
                return Path(x["__path__"])
            if "__tuple__" in x:
                return tuple(dec(v) for v in x["__tuple__"])
            if "__items__" in x:
                return {_hashable(dec(k)): dec(v) for k, v in x["__items__"]}
            return {k: dec(v) for k, v in x.items()}
        return x

    with malformed("the file's skeleton does not match its arrays",
                   "write it again with passivearm", width=80, kind=True):
        return dec(loads_json(skeleton, "the file's skeleton"))


def _hashable(k):
    return tuple(_hashable(v) for v in k) if isinstance(k, list) else k


def prefixed(arrays: dict[str, np.ndarray], prefix: str) -> dict[str, np.ndarray]:
    """The members of ``arrays`` stored under ``prefix`` (``prefix`` stripped)."""
    return {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}


class SavesFields:
    """``to_npz`` / ``from_npz`` for a dataclass whose fields :func:`pack` stores; the
    dataclasses nested in its fields are listed in ``_SAVE_TYPES``."""

    _SAVE_TYPES: tuple = ()

    def to_npz(self, path) -> Path:
        """Write every field to an NPZ (atomically; module doc); returns the path."""
        skeleton, arrays = pack(self, "fields")
        data: dict[str, Any] = {**arrays, "fields": np.array(skeleton)}
        atomic_write(path, lambda f: np.savez(f, **data), mode="wb")
        return Path(path)

    @classmethod
    def from_npz(cls, path):
        """Read what :meth:`to_npz` wrote (the same field values); ConfigError otherwise."""
        name = cls.__name__
        d = read_npz(path, f"{name}.to_npz", name)
        value = unpack(str(d["fields"]), d, (cls, *cls._SAVE_TYPES)) if "fields" in d else None
        if not isinstance(value, cls):
            raise ConfigError(f"{path} holds no {name}; write it with {name}.to_npz")
        return value


__all__ = ["SavesFields", "pack", "prefixed", "unpack"]
