"""The one result type of every time response: :class:`SimResult`, saved to CSV and NPZ.

The save vocabulary of every passivearm result type: ``to_npz(path)`` and ``to_csv(path)``
write (atomically) and return the path; the classmethod ``from_npz(path)`` (and
``from_csv`` where the table holds everything) reads it back.

Samples are taken at the control instants t_k = k dt_control (and the final time): the state
the controller saw, the torque it commanded (held over [t_k, t_k+1)), the brake states, the
singularity measure, and the operational coordinates.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from passivearm._files import LIMITS, loads_json, malformed, open_npz, open_regular
from passivearm.errors import ConfigError, UnknownNameError
from passivearm.model.base import MAX_JOINTS, joint_units
from passivearm.outdir import atomic_write
from passivearm.safetext import check_names, csv_row, read_csv_row
from passivearm.sim.status import RunStatus, coordinate_unit

#: what :meth:`SimResult.animate` hands the run to: ``animator(result, path, **options)``.
#: The package root (``passivearm/__init__.py``) installs the viewer's
#: :func:`passivearm.report.animate.animate` (imported on first use), so this layer names no
#: module above it (docs/design.md, the layers).
_animator: Callable[..., Path] | None = None


def set_animator(animator: Callable[..., Path] | None) -> None:
    """Install ``animator(result, path, **options) -> Path`` as what
    :meth:`SimResult.animate` calls (None: none; animate then says what to import)."""
    global _animator
    _animator = animator


@dataclass
class SimResult:
    """A simulated (or measured) run.

    Attributes
    ----------
    t : (N,) s.  q, qd : (N, n) rad, rad/s (m, m/s on slide joints).
    tau : (N, r) motor generalized forces: N m on hinge joints, N on slide joints.
    locked : (N, n) bool, brake states.  measure : (N,) singularity measure (NaN where the
    controller gives none).  p : (N, k) operational coordinates named ``coord_names``.
    ref : (N, r) reference of the controlled coordinates (NaN where none).
    joint_names, coord_names, controlled : names.  meta : the configuration that made it.
    joint_kinds : ``"hinge"`` or ``"slide"`` per joint (empty: every joint a hinge); sets the
        CSV units (rad, rad/s, N m or m, m/s, N).
    active : indices of the motor joints, one per tau column (empty: unknown, the first r).
    memory : the controller's memory after the last sample (from :func:`~passivearm.simulate`;
        not saved to files).
    arm_spec : the arm that made it as plain data (:func:`passivearm.model.describe.
        describe_arm`), so that the run can be redrawn (:meth:`animate`, ``passivearm view``);
        None for runs saved before it was recorded or of an arm it cannot describe.
    signals : name -> (N, k) array of other recorded signals (for example what the
        controller measured under hardware effects: ``q_meas``, ``qd_meas``, ``tau_applied``,
        ``stuck``); saved to both files.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    locked: np.ndarray
    measure: np.ndarray
    p: np.ndarray
    ref: np.ndarray
    joint_names: tuple[str, ...]
    coord_names: tuple[str, ...]
    controlled: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict)
    joint_kinds: tuple[str, ...] = ()
    active: tuple[int, ...] = ()
    memory: Any = field(default=None, repr=False, compare=False)
    arm_spec: dict | None = None
    signals: dict = field(default_factory=dict)
    #: the verdict (:class:`passivearm.sim.status.RunStatus`): achieved or not, and the
    #: events that matter; filled by every engine (None for a hand-made result)
    status: RunStatus | None = None

    def defer_status(self, assess: Callable[[SimResult], RunStatus]) -> None:
        """Compute :attr:`status` as ``assess(self)`` on its first read instead of now (the
        compiled rollouts do so: judging a run costs about as much as a second of it);
        setting :attr:`status` cancels it. ``assess`` gets the result as its argument so that
        it need not hold it: a result that referred to itself would be freed only by the
        cyclic garbage collector, and its arrays with it."""
        self.__dict__.pop("_status", None)
        self.__dict__["_status_pending"] = assess

    @property
    def events(self) -> tuple:
        """The run's :class:`~passivearm.sim.status.Event` list (empty without a status)."""
        return tuple(self.status.events) if self.status is not None else ()

    @property
    def achieved(self) -> bool | None:
        """Whether the run achieved its task (None without a status)."""
        return None if self.status is None else bool(self.status.achieved)

    def _kinds(self) -> tuple[str, ...]:
        return tuple(self.joint_kinds) or ("hinge",) * len(self.joint_names)

    def animate(self, path, *, arm=None, fps: float = 30.0, speed: float = 1.0,
                **options) -> Path:
        """Write an animation of the run to ``path`` (``.gif``, or ``.mp4`` with the ``viz``
        extra): the arm drawn at ``fps`` frames per second of video, ``speed`` seconds of run
        per second of video (1: real time, 0.25: four times slower). ``arm`` overrides the
        recorded :attr:`arm_spec`. Other options: :func:`passivearm.report.animate.animate`
        (which this hands the run to, through :func:`set_animator`)."""
        if _animator is None:
            raise ConfigError("no animator is installed; import passivearm (the package "
                              "installs passivearm.report.animate.animate) or call "
                              "passivearm.sim.result.set_animator")
        return _animator(self, path, arm=arm, fps=fps, speed=speed, **options)

    def coord(self, name: str) -> np.ndarray:
        """The logged coordinate ``name``, shape (N,)."""
        try:
            return self.p[:, self.coord_names.index(name)]
        except ValueError:
            raise UnknownNameError(f"coordinate {name!r} was not logged; logged: "
                                   f"{list(self.coord_names)}") from None

    def columns(self) -> tuple[list[str], np.ndarray]:
        """(header with units, table (N, columns)) as written to CSV."""
        units = [joint_units(k) for k in self._kinds()]
        r = self.tau.shape[1]
        motors = list(self.active) if len(self.active) == r else list(range(r))
        head = ["t [s]"]
        cols = [self.t[:, None]]
        head += [f"{j} [{u[0]}]" for j, u in zip(self.joint_names, units, strict=True)]
        cols.append(self.q)
        head += [f"{j}_dot [{u[1]}]" for j, u in zip(self.joint_names, units, strict=True)]
        cols.append(self.qd)
        head += [f"tau_{i} [{units[j][2] if j < len(units) else 'N m'}]"
                 for i, j in enumerate(motors)]
        cols.append(self.tau)
        head += [f"{c} [{coordinate_unit(c)}]" for c in self.coord_names]
        cols.append(self.p)
        head += [f"{c}_ref [{coordinate_unit(c)}]" for c in self.controlled]
        cols.append(self.ref)
        head += [f"{j}_locked [bool]" for j in self.joint_names]
        cols.append(self.locked.astype(float))
        head += ["measure [1]"]
        cols.append(self.measure[:, None])
        for name, v in self.signals.items():
            v = np.asarray(v, float).reshape(self.t.size, -1)
            head += [f"{name}[{i}]" for i in range(v.shape[1])]
            cols.append(v)
        return head, np.hstack(cols)

    def to_csv(self, path) -> Path:
        """Write a CSV (one header row with units, a comment row with the config)."""
        return self._write_csv(path)

    def _write_csv(self, path, extra: dict | None = None) -> Path:
        """:meth:`to_csv` with ``extra`` keys added to the comment row's JSON (the result
        types built on a run, e.g. :class:`passivearm.motion.run.PTPRun`, put theirs there)."""
        head, table = self.columns()

        def write(f):
            # one quoted cell (a spreadsheet shows the JSON as text in A1, never a formula)
            f.write(csv_row(["# " + json.dumps(json_data({
                "joint_names": self.joint_names, "coord_names": self.coord_names,
                "controlled": self.controlled, "joint_kinds": self._kinds(),
                "active": self.active, "meta": self.meta,
                "arm_spec": self.arm_spec,
                "status": self._status_dict(),
                "signals": {k: [int(np.asarray(v).reshape(self.t.size, -1).shape[1]),
                                str(np.asarray(v).dtype)] for k, v in self.signals.items()},
                **(extra or {})}))]))
            f.write(csv_row(head))
            np.savetxt(f, table, delimiter=",", fmt="%.10g")

        atomic_write(path, write)
        return Path(path)

    def to_npz(self, path) -> Path:
        """Write every array and the names and config to an NPZ."""
        arrays: dict[str, Any] = dict(self.npz_arrays())
        atomic_write(path, lambda f: np.savez(f, **arrays), mode="wb")
        return Path(path)

    def npz_arrays(self) -> dict[str, np.ndarray]:
        """What :meth:`to_npz` writes, as ``{key: array}`` (the result types that hold runs
        store them with these keys under a prefix; :meth:`from_arrays` reads them back)."""
        arrays: dict[str, Any] = {k: getattr(self, k) for k in (
            "t", "q", "qd", "tau", "locked", "measure", "p", "ref")}
        names: dict[str, Any] = {"joint_names": np.array(self.joint_names), "coord_names":
                 np.array(self.coord_names), "controlled": np.array(self.controlled, dtype=str),
                 "meta": np.array(json.dumps(json_data(self.meta))),
                 "joint_kinds": np.array(self._kinds(), dtype=str),
                 "active": np.array(self.active, dtype=np.int64),
                 "status": np.array(json.dumps(json_data(self._status_dict())))}
        if self.arm_spec is not None:
            names["arm_spec"] = np.array(json.dumps(json_data(self.arm_spec)))
        sigs: dict[str, Any] = {f"signal__{k}": np.asarray(v) for k, v in self.signals.items()}
        return {**arrays, **names, **sigs}

    def _status_dict(self):
        return None if self.status is None else self.status.as_dict()

    @staticmethod
    def _status_from(d):
        """The saved verdict ``d`` read back; TypeError (a file's one line, in the readers)
        unless its types are the ones :meth:`RunStatus.as_dict` writes: a verdict stored
        as the text 'False' is not read as achieved."""
        if not d:
            return None
        if not (isinstance(d, dict) and isinstance(d.get("status"), str)
                and isinstance(d.get("achieved"), bool)
                and isinstance(d.get("message", ""), str)
                and isinstance(d.get("events", []), list)
                and all(isinstance(e, dict) and isinstance(e.get("kind"), str)
                        for e in d.get("events", []))):
            raise TypeError("its status is not a verdict written by passivearm (status, "
                            "achieved as true/false, events)")
        return RunStatus.from_dict(_unjsonable(d))

    @classmethod
    def from_npz(cls, path) -> SimResult:
        """Read a result written by :meth:`to_npz`; :class:`~passivearm.errors.ConfigError`
        (one line) for a missing, truncated or foreign file."""
        return cls.from_arrays(read_npz(path), path)

    def _checked_names(self, path) -> SimResult:
        """``self`` once its joint, coordinate and signal names pass
        :func:`passivearm.safetext.check_names` (:class:`~passivearm.errors.UnsafeNameError`
        naming ``path`` otherwise): a run file's names reach the viewer, reports and CSV."""
        src = f"run file {path}"
        check_names(self.joint_names, "joint name", src)
        check_names(self.coord_names, "coordinate name", src)
        check_names(self.controlled, "controlled coordinate", src)
        check_names(self.signals, "signal name", src)
        return self

    @classmethod
    def from_arrays(cls, d: dict, path="the file") -> SimResult:
        """The result whose :meth:`npz_arrays` are ``d``; ConfigError naming ``path`` if
        keys are missing or the arrays do not make one run (:func:`check_run`)."""
        fix = "write it again with SimResult.to_npz"
        with malformed(f"{path} is not a complete passivearm run file", fix):
            extra: dict[str, Any] = {}
            if "joint_kinds" in d:
                extra = {"joint_kinds": _names(d["joint_kinds"]),
                         "active": tuple(int(i) for i in np.asarray(d["active"]).reshape(-1))}
            if "arm_spec" in d:
                extra["arm_spec"] = _json_member(d, "arm_spec", path)
            status = _json_member(d, "status", path) if "status" in d else None
            res = cls(**{k: d[k] for k in ("t", "q", "qd", "tau", "measure", "p", "ref")},
                      locked=np.asarray(d["locked"]).astype(bool),
                      joint_names=_names(d["joint_names"]),
                      coord_names=_names(d["coord_names"]),
                      controlled=_names(d["controlled"]),
                      meta=_unjsonable(_json_member(d, "meta", path)), **extra,
                      signals={k[len("signal__"):]: d[k] for k in d
                               if k.startswith("signal__")})
            check_run(res, path, fix)
            res.status = cls._status_from(status)
            return res._checked_names(path)

    @classmethod
    def from_csv(cls, path) -> SimResult:
        """Read a result written by :meth:`to_csv`; :class:`~passivearm.errors.ConfigError`
        (one line) for a truncated or foreign file (:func:`check_run`)."""
        info, table = read_run_csv(path)
        fix = "write it again with SimResult.to_csv"
        with malformed(f"{path} is not a complete passivearm run file", fix):
            joints, coords = _names(info["joint_names"]), _names(info["coord_names"])
            ctrl = _names(info["controlled"])
            n, k, c = len(joints), len(coords), len(ctrl)
            sig = info.get("signals", {})
            widths = {name: (int(w), np.dtype(str(dtype))) for name, (w, dtype) in sig.items()}
            if any(dt.kind not in "fiub" for _, dt in widths.values()):
                raise ConfigError(f"{path}: a signal's type in its header is not a number "
                                  f"type; {fix}")
            ns = sum(w for w, _ in widths.values())
            r = table.shape[1] - (1 + 3 * n + k + c + 1) - ns
            if r < 0 or min((w for w, _ in widths.values()), default=0) < 0:
                raise ConfigError(f"{path} has {table.shape[1]} columns, fewer than its header "
                                  f"names ({n} joints, {k} coordinates, {c} controlled, {ns} "
                                  f"signal columns); {fix}")
            edges = np.cumsum([1, n, n, r, k, c, n, 1])
            parts = np.split(table, edges, axis=1)
            signals, j = {}, 0
            for name, (w, dtype) in widths.items():
                signals[str(name)] = parts[8][:, j:j + w].astype(dtype)
                j += w
            res = cls(t=table[:, 0], q=parts[1], qd=parts[2], tau=parts[3], p=parts[4],
                      ref=parts[5], locked=parts[6] > 0.5, measure=parts[7][:, 0],
                      joint_names=joints, coord_names=coords, controlled=ctrl,
                      meta=_unjsonable(info.get("meta") or {}),
                      joint_kinds=_names(info.get("joint_kinds", ())),
                      active=tuple(int(i) for i in info.get("active", ())),
                      arm_spec=info.get("arm_spec"), signals=signals)
            check_run(res, path, fix)
            res.status = cls._status_from(info.get("status"))
            return res._checked_names(path)

    @classmethod
    def load(cls, path) -> SimResult:
        """Read a result written by :meth:`to_npz` or :meth:`to_csv` (by the suffix)."""
        path = _existing(path)
        return cls.from_npz(path) if path.suffix == ".npz" else cls.from_csv(path)


def _names(value) -> tuple[str, ...]:
    """A tuple of names from a saved array or list; TypeError for anything but strings."""
    items = np.asarray(value).reshape(-1).tolist() if isinstance(value, np.ndarray) else value
    if isinstance(items, (str, bytes)) or not all(isinstance(x, str) for x in items):
        raise TypeError(f"names must be a list of strings, not {str(value)[:40]!r}")
    return tuple(items)


def _json_member(d: dict, key: str, path):
    """The JSON text saved as the NPZ member ``key``, parsed (bounded, one line if not)."""
    v = d[key]
    if not (isinstance(v, np.ndarray) and v.ndim == 0 and v.dtype.kind == "U"):
        raise ConfigError(f"{path}: its {key} is not a JSON text; write it again with "
                          "SimResult.to_npz")
    return loads_json(str(v), f"{path} (its {key})")




def check_run(res: SimResult, path="the run", fix: str = "write it again with passivearm"
              ) -> None:
    """:class:`~passivearm.errors.ConfigError` (one line naming ``path``) unless the arrays
    of ``res`` make one run of N samples: t (N,) finite and non-decreasing; q, qd, locked
    (N, n) with n joint names; tau (N, r), r <= n (and ``active`` empty or r indices below
    n); measure (N,); p (N, k) with k coordinate names; ref (N, c) with c controlled names;
    each signal N rows; every array numbers; joint kinds empty or n of hinge/slide."""
    def bad(why):
        raise ConfigError(f"{path} is not a valid passivearm run: {why}; {fix}")

    n, k, c = len(res.joint_names), len(res.coord_names), len(res.controlled)
    if max(n, c, k // 8) > MAX_JOINTS:
        bad(f"it names {n} joints, {c} controlled and {k} coordinates; an arm has at most "
            f"{MAX_JOINTS} joints (and {8 * MAX_JOINTS} coordinates)")
    arrays = {}
    for key in ("t", "q", "qd", "tau", "locked", "measure", "p", "ref"):
        a = getattr(res, key)
        if not isinstance(a, np.ndarray) or a.dtype.kind not in "fiub":
            bad(f"{key} is not an array of numbers")
        arrays[key] = a
    t = arrays["t"]
    if t.ndim != 1 or t.size == 0:
        bad(f"t has shape {t.shape}; it must be (N,) with N >= 1 samples")
    N = t.size
    if not np.all(np.isfinite(t)):
        bad(f"t holds {int(np.sum(~np.isfinite(t)))} non-finite times (NaN or inf)")
    if N > 1 and np.any(np.diff(t) < 0):
        bad(f"t decreases at sample {int(np.argmax(np.diff(t) < 0)) + 1}; times must not "
            "decrease")
    r = arrays["tau"].shape[1] if arrays["tau"].ndim == 2 else -1
    want = {"q": (N, n), "qd": (N, n), "locked": (N, n), "measure": (N,), "p": (N, k),
            "ref": (N, c), "tau": (N, r)}
    for key, shape in want.items():
        if arrays[key].shape != shape:
            shown = tuple("r" if s == -1 else s for s in shape)
            bad(f"{key} has shape {arrays[key].shape}; a run of {N} samples with {n} joints, "
                f"{k} coordinates and {c} controlled needs {shown}")
    if r > n:
        bad(f"it has {r} torque columns, more than its {n} joints")
    if res.active and (len(res.active) != r or not all(0 <= i < n for i in res.active)):
        bad(f"active = {list(res.active)[:8]} must be {r} joint indices below {n}")
    if res.joint_kinds and (len(res.joint_kinds) != n or not set(res.joint_kinds)
                            <= {"hinge", "slide"}):
        bad(f"joint_kinds must be {n} of 'hinge' or 'slide'")
    if not isinstance(res.meta, dict):
        bad("its meta is not a table")
    if res.arm_spec is not None and not isinstance(res.arm_spec, dict):
        bad("its arm_spec is not a table")
    for name, v in res.signals.items():
        if not isinstance(v, np.ndarray) or v.dtype.kind not in "fiub" or v.ndim < 1 \
                or v.shape[0] != N:
            bad(f"signal {name!r} must be numbers with {N} rows (one per sample)")


def _get_status(self) -> RunStatus | None:
    pending = self.__dict__.pop("_status_pending", None)
    if pending is not None:
        self.__dict__["_status"] = pending(self)
    return self.__dict__.get("_status")


def _set_status(self, value: RunStatus | None) -> None:
    self.__dict__.pop("_status_pending", None)
    self.__dict__["_status"] = value


# the dataclass field ``status`` read and written through a property, so that its value may
# be computed on first read (SimResult.defer_status); the generated __init__, repr, eq and
# dataclasses.replace go through it as through a plain attribute
SimResult.status = property(  # type: ignore[assignment]
    _get_status, _set_status,
    doc="The verdict (:class:`passivearm.sim.status.RunStatus`): achieved or not, and the "
        "events that matter; filled by every engine (None for a hand-made result).")


def read_npz(path, writer: str = "SimResult.to_npz", what: str = "run") -> dict[str, np.ndarray]:
    """Every array of the NPZ at ``path``, loaded (no pickles; the file and its members
    bounded by :func:`passivearm._files.open_npz`);
    :class:`~passivearm.errors.ConfigError` (one line, naming the kind of file ``what`` and
    ``writer``, what writes such files) for a missing, truncated or foreign file."""
    path = _existing(path)
    try:
        with open_npz(path, f"{what} file") as f, np.load(f, allow_pickle=False) as d:
            return {k: d[k] for k in d.files}
    except ConfigError:
        raise
    except (OSError, ValueError, KeyError, EOFError, MemoryError, zipfile.BadZipFile) as e:
        why = " ".join(str(e).split())[:120] or type(e).__name__
        raise ConfigError(f"{path} is not a complete passivearm {what} file ({why}); write "
                          f"it again with {writer}") from None


def _comment_row(f, limit: int) -> str:
    """The first row of a run CSV, ``# {json}``: one quoted cell (:func:`csv_row`), or the
    bare line older versions wrote (at most ``limit`` characters of it)."""
    head = f.read(1)
    if head == '"':
        f.seek(0)
        row = read_csv_row(f) or [""]
        return row[0]
    return head + f.readline(limit)


def read_run_csv(path) -> tuple[dict, np.ndarray]:
    """(the comment row's JSON, the table) of a CSV written by :meth:`SimResult.to_csv`;
    ConfigError (one line) for a truncated or foreign file (bounded by
    :func:`passivearm._files.open_regular`: a regular file of at most ``LIMITS["data"]``
    bytes, a JSON row of at most ``LIMITS["json"]`` nested at most ``MAX_DEPTH`` deep)."""
    path = _existing(path)
    fix = "write it again with SimResult.to_csv"
    with open_regular(path, "run file", "data") as raw:
        try:
            f = io.TextIOWrapper(raw, encoding="utf-8")
            first = _comment_row(f, LIMITS["json"] + 3)
            if not first.startswith("# "):
                raise ConfigError(f"{path} is not a passivearm run file (no JSON header); {fix}")
            info = loads_json(first[2:], f"{path} (its JSON header)")
            if not isinstance(info, dict):
                raise ConfigError(f"{path} is not a passivearm run file (no JSON header); "
                                  f"{fix}")
            read_csv_row(f)  # the header (quoted cells may span lines; names are in info)
            table = np.loadtxt(f, delimiter=",", ndmin=2)
        except (OSError, ValueError, UnicodeDecodeError, MemoryError) as e:
            if isinstance(e, ConfigError):
                raise
            why = " ".join(str(e).split())[:120] or type(e).__name__
            raise ConfigError(f"{path} is not a complete passivearm run file ({why}); "
                              f"{fix}") from None
    return info, table


def _existing(path) -> Path:
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"result file {path} does not exist")
    if path.is_dir():
        raise ConfigError(f"result file {path} is a directory; give a .npz or .csv run")
    return path


_NONFINITE = {"nan": float("nan"), "inf": float("inf"), "-inf": float("-inf")}


def _unjsonable(x):
    """The inverse of :func:`json_data` for the non-finite floats it wrote as strings."""
    if isinstance(x, dict):
        return {k: _unjsonable(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_unjsonable(v) for v in x]
    if isinstance(x, str) and x in _NONFINITE:
        return _NONFINITE[x]
    return x


def _nonfinite_text(x):
    return str(x) if isinstance(x, float) and not math.isfinite(x) else x


def json_data(x, leaf=_nonfinite_text):
    """``x`` as JSON data: dicts (str keys), lists, tuples and arrays as lists, numpy scalars
    as Python ones, every other value through ``leaf`` (default: a non-finite float as the
    text 'nan', 'inf' or '-inf', which :func:`_unjsonable` reads back)."""
    if isinstance(x, dict):
        return {str(k): json_data(v, leaf) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_data(v, leaf) for v in x]
    if isinstance(x, np.ndarray):
        return json_data(x.tolist(), leaf)
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return leaf(x.item())
    return leaf(x)
