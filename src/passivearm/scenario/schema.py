"""The scenario file's schema: its tables and keys, and the one-line checks of their
values (docs/scenario.md)."""

from __future__ import annotations

import math
from collections.abc import Callable

from passivearm.errors import ConfigError, PassiveArmError
from passivearm.safetext import check_name

_REF_TYPES = ("step", "ramp", "trapezoid", "constant_velocity", "csv")


# -- value checks ------------------------------------------------------------------------------
def _finite(v) -> bool:
    """A TOML number that is a finite float (an integer of 400 digits is not)."""
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


class _Checker:
    """Reads one scenario table, naming ``section.key`` in every error."""

    def __init__(self, source: str, section: str, table, allowed: dict[str, str]):
        self.source, self.section = source, section
        if not isinstance(table, dict):
            self.fail(None, table, "must be a table")
        self.table = table
        unknown = [k for k in table if k not in allowed]
        if unknown:
            k = unknown[0]
            raise ConfigError(
                f"{source}: unknown key {self.key(k)} = {table[k]!r}; allowed in "
                f"[{section or 'top level'}]: {', '.join(allowed)}")

    def key(self, k):
        return f"{self.section}.{k}" if self.section else k

    def fail(self, k, value, why):
        if k is None:
            raise ConfigError(f"{self.source}: [{self.section or 'top level'}]: {why}")
        raise ConfigError(f"{self.source}: {self.key(k)} = {value!r}: {why}")

    def has(self, k):
        return k in self.table

    def get(self, k, default=None):
        return self.table.get(k, default)

    def number(self, k, default=None, *, positive=False, nonneg=False, required=False):
        if k not in self.table:
            if required:
                self.fail(k, None, "is required")
            return default
        v = self.table[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v):
            self.fail(k, v, "must be a finite number")
        if positive and not v > 0:
            self.fail(k, v, "must be > 0")
        if nonneg and v < 0:
            self.fail(k, v, "must be >= 0")
        return float(v)

    def integer(self, k, default=None, *, choices=None, minimum=None):
        if k not in self.table:
            return default
        v = self.table[k]
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(k, v, "must be an integer")
        if choices is not None and v not in choices:
            self.fail(k, v, f"must be one of {list(choices)}")
        if not _finite(v):
            self.fail(k, v, "is too large")
        if minimum is not None and v < minimum:
            self.fail(k, v, f"must be >= {minimum}")
        return int(v)

    def boolean(self, k, default=None):
        if k not in self.table:
            return default
        v = self.table[k]
        if not isinstance(v, bool):
            self.fail(k, v, "must be true or false")
        return v

    def name(self, k, default=None):
        """A string that is a name (:func:`passivearm.safetext.check_name`)."""
        v = self.string(k, default)
        return v if v is None else check_name(v, self.key(k), self.source)

    def string(self, k, default=None, *, choices=None, required=False):
        if k not in self.table:
            if required:
                self.fail(k, None, "is required")
            return default
        v = self.table[k]
        if not isinstance(v, str):
            self.fail(k, v, "must be a string")
        if choices is not None and v not in choices:
            self.fail(k, v, f"must be one of {', '.join(map(repr, choices))}")
        return v

    def vector(self, k, default=None, *, length=None, positive=False, nonneg=False,
               required=False, scalar_ok=True):
        if k not in self.table:
            if required:
                self.fail(k, None, "is required")
            return default
        v = self.table[k]
        items = [v] if (scalar_ok and isinstance(v, (int, float))
                        and not isinstance(v, bool)) else v
        if not isinstance(items, list) or not items or any(
                isinstance(x, bool) or not isinstance(x, (int, float)) or not _finite(x)
                for x in items):
            self.fail(k, v, "must be a number or a non-empty list of finite numbers")
        if length is not None and len(items) not in (1, length):
            self.fail(k, v, f"must have {length} entries (or 1)")
        if positive and any(x <= 0 for x in items):
            self.fail(k, v, "entries must be > 0")
        if nonneg and any(x < 0 for x in items):
            self.fail(k, v, "entries must be >= 0")
        return [float(x) for x in items]

    def names(self, k, default=None):
        if k not in self.table:
            return default
        v = self.table[k]
        items = [v] if isinstance(v, (str, int)) and not isinstance(v, bool) else v
        if not isinstance(items, list) or any(
                isinstance(x, bool) or not isinstance(x, (str, int)) for x in items):
            self.fail(k, v, "must be a name or a list of joint names or indices")
        for x in items:
            if isinstance(x, str):
                check_name(x, f"name in {self.key(k)}", self.source)
        return list(items)

    def wrap(self, k, build: Callable):
        """Run ``build()``, turning a library error (or a numeric overflow) into a
        ConfigError naming ``k``."""
        try:
            return build()
        except ConfigError as e:
            if str(e).startswith(self.source):
                raise
            self.fail(k, self.table.get(k) if k is not None else None, str(e))
        except (PassiveArmError, ValueError, OverflowError, ZeroDivisionError) as e:
            self.fail(k, self.table.get(k) if k is not None else None, str(e))


# -- the scenario --------------------------------------------------------------------------
_TOP = {"name": "output file stem", "description": "free text", "arm": "table",
        "initial": "table", "control": "table", "reference": "table", "simulation": "table",
        "brake_schedule": "array of tables", "seed": "integer", "friction": "table",
        "actuator": "table", "brake": "table", "disturbance": "array of tables",
        "sensor": "table", "computation": "table", "model_error": "table",
        "hardware": "table"}
_ARM = {"file": "", "model": "", "masses": "", "lengths": "", "com": "", "inertia": "",
        "rotor_inertia": "", "viscous": "", "coulomb": "", "coulomb_velocity": "",
        "gravity": "", "joint_names": "", "passive": "", "brakes": "", "torque_limit": ""}
_PAPER_ONLY_OVERRIDES = ("viscous", "coulomb", "coulomb_velocity", "passive", "brakes",
                         "torque_limit")
_INITIAL = {"tip": "", "branch": "", "q": "", "qd": "", "locked": ""}
_CONTROL = {"controlled": "", "omega": "", "integral": "", "kp": "", "kv": "", "ki": "",
            "integral_limit": "", "policy": "", "threshold": "", "damping": "",
            "feedforward": ""}
_REFERENCE = {"type": "", "target": "", "start": "", "speed": "", "rise_time": "",
              "velocity": "", "vmax": "", "amax": "", "t0": "", "file": ""}
_SIMULATION = {"duration": "", "dt": "", "substeps": "", "integrator_dt": "", "log": ""}
_BRAKE = {"t": "", "joint": "", "locked": ""}
_FRICTION = ("viscous", "coulomb", "static", "stribeck_velocity")
_ACTUATOR = ("torque_limit", "rate_limit", "lag", "gear", "rotor_inertia", "noise_std",
             "ripple", "ripple_cycles", "ripple_phase")
_BRAKE_FX = ("engage_delay", "release_delay", "holding_torque", "kinetic_torque")
_DISTURBANCE = {"joint": "", "frame": "", "torque": "", "force": "", "t0": "", "t1": ""}
_SENSOR = {"resolution": "", "counts_per_rev": "", "noise": "", "bias": "", "velocity": "",
           "velocity_noise": "", "velocity_bias": "", "cutoff": "", "acceleration_std": ""}
_COMPUTATION = {"delay": "", "jitter": ""}
#: [hardware] (docs/hardware.md): the same settings as ``passivearm hardware``'s options
_HARDWARE = {"can": "CAN channel", "interface": "python-can interface", "period": "s",
             "duration": "s (default simulation.duration)",
             "motor": "{joint = 'ID:MODEL'} driven joints",
             "encoder": "{joint = 'ID:MODEL'} passive joints (motors in zero-torque mode)",
             "direction": "{joint = 1 or -1}", "offset": "{joint = rad}",
             "range": "{joint = [lo, hi]} rad", "velocity_limit": "rad/s or {joint = rad/s}",
             "torque_limit": "N m", "timeout": "s", "saturation_time": "s",
             "read_budget": "fraction of the period", "start_timeout": "s",
             "zero": "joints to re-zero at the start",
             "overrun": "'catch_up' or 'skip'"}


def _vector_or_inf(c, k, **opts):
    """A vector that may contain the string "inf" (no limit)."""
    v = c.get(k)
    if v is None:
        return None
    items = v if isinstance(v, list) else [v]
    if any(x == "inf" for x in items):
        out = []
        for x in items:
            if x == "inf":
                out.append(math.inf)
            elif isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                c.fail(k, v, "must be numbers or \"inf\"")
            else:
                out.append(float(x))
        return out
    return c.vector(k, **opts)


