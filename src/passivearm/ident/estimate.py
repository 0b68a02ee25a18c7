"""Least-squares identification of the base parameters from recorded motor torques and
measured positions (docs/method.md section 13).

    q_f = filtfilt(butter(order, cutoff), q_meas),   qd = d q_f / dt,   qdd = d qd / dt
    tau_f = filtfilt(butter(order, cutoff), tau)    (the same zero-phase filter)
    [tau_f,a(t_k); 0] = Y_B(q_f, qd, qdd)(t_k) beta + e_k

Only positions and motor torques are used; velocities and accelerations come from the
zero-phase (forward-backward) filter, so they carry no lag. Rows used: every active joint's
torque equation, and the passive joints' equations while their brake is released (their
torque is then known to be zero: the passive joint still informs the fit, through the
coupling). A locked passive joint's torque is the brake's, unknown: its rows are dropped.
Samples within ``guard`` s of a brake change (an impact, which the filter smears) and at
the record's ends (filter transients) are dropped too.

Ordinary least squares on equations in N m: the passive rows (z = 0) are not reweighted,
because their residual grows with the passive link's parameters (the noise of qdd times
them), so weighting them by their own small residual would shrink those parameters towards
zero (an errors-in-variables bias). Reported: beta with standard errors
sigma_i = sqrt(s^2 [(A^T A)^-1]_ii), the condition number of A with unit-norm columns, and
the relative residual ||A beta - z|| / ||z||. The torque held over [t_k, t_k+1) is
averaged with the previous one, (tau_k-1 + tau_k) / 2, the torque the central difference
at t_k sees.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import butter, filtfilt

from passivearm.errors import ConfigError, ModelError
from passivearm.ident.regressor import (
    BaseParameters,
    Regressor,
    base_parameters,
    planar_from_standard,
    regressor,
)
from passivearm.ident.urdf_out import urdf_from_standard
from passivearm.model.armfile import arm_text
from passivearm.model.describe import arm_from_spec, describe_arm
from passivearm.outdir import OutputSet
from passivearm.safetext import check_names, csv_row, read_csv_row
from passivearm.sim.result import SimResult, atomic_write, read_npz
from passivearm.sim.saving import pack, unpack


@dataclass
class Record:
    """Recorded data: t (N,) s, q (N, n) measured positions, rad; tau (N, r) motor torques,
    N m; locked (N, n) brake states; joint_names."""

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    locked: np.ndarray
    joint_names: tuple[str, ...]


def record_from_result(res) -> Record:
    """A :class:`Record` of a :class:`~passivearm.sim.SimResult`: the sensor's positions
    (``signals["q_meas"]``) if recorded, else q; the torque that entered the actuator
    (``signals["tau_applied"]``) if recorded, else the commanded torque."""
    q = res.signals.get("q_meas", res.q)
    tau = res.signals.get("tau_applied", res.tau)
    return Record(np.asarray(res.t, float), np.asarray(q, float), np.asarray(tau, float),
                  np.asarray(res.locked, bool), tuple(res.joint_names))


#: the header names a plain CSV's time column may have (case ignored, units in brackets
#: after the name ignored)
TIME_COLUMNS = ("t", "time", "t_s", "time_s", "timestamp")


def load_record(path, arm=None) -> Record:
    """Read a data file: a result written by ``SimResult.to_csv`` / ``to_npz``, or a plain
    CSV with a header row: the time (a column named ``t`` or ``time``, :data:`TIME_COLUMNS`,
    s), one column per joint named by the joint (rad), torque columns named ``tau_0 ..
    tau_{r-1}`` or ``tau_<joint>`` (N m), and optionally ``<joint>_locked`` (0/1). Units in
    brackets after a name are ignored. :class:`ConfigError` (one line) for a missing file,
    one that is not a regular file of at most ``passivearm._files.LIMITS["data"]`` bytes of
    UTF-8 text, no time column, missing columns, or times that do not increase."""
    import io

    from passivearm._files import decode, open_regular

    path = Path(path)
    if not path.exists():
        raise ConfigError(f"data file {path} does not exist")
    with open_regular(path, "data file", "data") as f:
        first = f.readline(1 << 16)
    if path.suffix == ".npz":
        return record_from_result(SimResult.load(path))
    if first.startswith((b"# ", b'"# ')):  # a run file (SimResult.to_csv)
        return record_from_result(SimResult.load(path))
    if arm is None:
        raise ConfigError("a plain CSV needs the arm (its joint names) to read the columns")
    from passivearm._files import read_bytes

    text = decode(read_bytes(path, "data file", "data"), f"data file {path.name}")
    body = io.StringIO(text)
    head = [h.split("[")[0].strip() for h in read_csv_row(body) or []]
    times = [i for i, h in enumerate(head) if h.lower() in TIME_COLUMNS]
    if not times:
        raise ConfigError(f"{path.name}: no time column in the header {head[:6]}; name it "
                          f"one of {', '.join(TIME_COLUMNS)} (a unit in brackets may "
                          "follow, e.g. 't [s]')")
    if len(times) > 1:
        raise ConfigError(f"{path.name}: {len(times)} time columns in the header "
                          f"({[head[i] for i in times]}); keep one")
    try:
        table = np.loadtxt(body, delimiter=",", ndmin=2)
    except (ValueError, MemoryError) as e:
        why = " ".join(str(e).split())[:120]
        raise ConfigError(f"{path.name}: not a numeric CSV after the header: {why}") from None
    if table.shape[1] != len(head):
        raise ConfigError(f"{path.name}: {len(head)} header names but {table.shape[1]} columns")
    check_names(head, "column name", path.name)
    names = arm.joint_names
    missing = [j for j in names if j not in head]
    if missing:
        raise ConfigError(f"{path.name}: no position column for joints {missing}; the header "
                          f"must name every joint ({list(names)})")
    act = arm.actuation.active
    tcols = []
    for i, j in enumerate(act):
        for cand in (f"tau_{i}", f"tau_{names[j]}"):
            if cand in head:
                tcols.append(head.index(cand))
                break
        else:
            raise ConfigError(f"{path.name}: no torque column for motor {i} (joint "
                              f"{names[j]!r}): name it tau_{i} or tau_{names[j]}")
    lk = np.zeros((table.shape[0], arm.n), bool)
    for i, j in enumerate(names):
        if f"{j}_locked" in head:
            lk[:, i] = table[:, head.index(f"{j}_locked")] > 0.5
    return Record(table[:, times[0]], table[:, [head.index(j) for j in names]],
                  table[:, tcols], lk, tuple(names))


@dataclass
class Identification:
    """What :func:`identify` found.

    Attributes
    ----------
    names : base parameter descriptions.  estimates, std_errors : (b,).
    condition_number : of the weighted regressor with unit-norm columns.
    residual : relative fit residual ||A beta - z|| / ||z||.  rows : equations used.
    base : :class:`~passivearm.ident.regressor.BaseParameters`.  regressor : the
    :class:`~passivearm.ident.regressor.Regressor`.  standard : (p,) the realised standard
    parameters (closest to the prior).  arm : the identified arm, loadable by the controller.
    """

    names: tuple[str, ...]
    estimates: np.ndarray
    std_errors: np.ndarray
    condition_number: float
    residual: float
    rows: int
    base: BaseParameters
    regressor: Regressor
    standard: np.ndarray
    arm: object
    info: dict = field(default_factory=dict)

    def table(self) -> list[dict]:
        return [{"parameter": n, "estimate": float(e), "std_error": float(s),
                 "relative_std_error": float(s / abs(e)) if e else float("inf")}
                for n, e, s in zip(self.names, self.estimates, self.std_errors, strict=True)]

    def summary(self) -> dict:
        return {"base_parameters": self.table(), "condition_number": self.condition_number,
                "residual": self.residual, "rows": self.rows,
                "standard_parameters": dict(zip(self.regressor.names,
                                                map(float, self.standard), strict=True)),
                **self.info}

    # -- the save vocabulary (docs/design.md, "Saving") -----------------------------------
    def to_npz(self, path) -> Path:
        """Write the whole identification to an NPZ (atomically) and return the path: the
        estimates, their standard errors, the base-parameter map, the regressor's names and
        prior values, and both arms (the prior and the identified one) as
        :func:`~passivearm.model.describe.describe_arm` data. :meth:`from_npz` reads it."""
        prior, found = describe_arm(self.regressor.arm), describe_arm(self.arm)
        if prior is None or found is None:
            raise ConfigError("this identification's arm cannot be described as data; write "
                              "it with save(out_dir) (JSON and the arm file)")
        b, r = self.base, self.regressor
        skeleton, arrays = pack({
            "names": self.names, "estimates": self.estimates, "std_errors": self.std_errors,
            "condition_number": self.condition_number, "residual": self.residual,
            "rows": self.rows, "standard": self.standard, "info": self.info, "arm": found,
            "base": {"keep": b.keep, "dep": b.dep, "K": b.K, "zero": b.zero,
                     "names": b.names},
            "regressor": {"arm": prior, "names": r.names, "values": r.values,
                          "kind": r.kind, "friction": r.friction}}, "ident")
        data: dict[str, Any] = {**arrays, "identification": np.array(skeleton)}
        atomic_write(path, lambda f: np.savez(f, **data), mode="wb")
        return Path(path)

    @classmethod
    def from_npz(cls, path) -> Identification:
        """Read an identification written by :meth:`to_npz` (the same numbers; the arms
        rebuilt with :func:`~passivearm.model.describe.arm_from_spec`)."""
        d = read_npz(path, "Identification.to_npz", "identification")
        if "identification" not in d:
            raise ConfigError(f"{path} is not a passivearm identification file; write it "
                              "with Identification.to_npz")
        v = unpack(str(d["identification"]), d)
        b, r = v["base"], v["regressor"]
        return cls(tuple(v["names"]), v["estimates"], v["std_errors"],
                   float(v["condition_number"]), float(v["residual"]), int(v["rows"]),
                   BaseParameters(b["keep"], b["dep"], b["K"], b["zero"], tuple(b["names"])),
                   Regressor(arm_from_spec(r["arm"]), tuple(r["names"]), r["values"],
                             r["kind"], bool(r["friction"])),
                   v["standard"], arm_from_spec(v["arm"]), v["info"])

    def to_csv(self, path) -> Path:
        """Write the base-parameter table (atomically) and return the path: ``parameter,
        estimate,std_error,relative_std_error`` (each base parameter a combination of
        standard parameters in SI units, named as in :attr:`names`)."""
        def write(f):
            f.write(csv_row(["parameter", "estimate", "std_error", "relative_std_error"]))
            for row in self.table():
                f.write(csv_row([row["parameter"], repr(row["estimate"]), repr(row["std_error"]),
                                 repr(row["relative_std_error"])]))

        atomic_write(path, write)
        return Path(path)

    def save(self, out_dir) -> list[Path]:
        """Write ``identification.json`` and the arm file (``arm.toml`` for a planar arm,
        ``arm.urdf`` for a URDF arm) into out_dir as one output set
        (:class:`passivearm.outdir.OutputSet`); returns the paths (the arm file first)."""
        arm_name = "arm.toml" if self.regressor.kind == "planar" else "arm.urdf"
        # one output set (passivearm.outdir): files of the user's in out_dir are never
        # replaced, a previous identification's are
        with OutputSet(out_dir, expect=["identification.json", arm_name]) as outs:
            text = json.dumps(self.summary(), indent=2)
            atomic_write(outs.stage / "identification.json", lambda f: f.write(text + "\n"))
            save_arm(self.arm, outs.stage / arm_name)
            return outs.commit(summary="identification.json")


def save_arm(arm, path) -> Path:
    """Write ``arm``'s file (:func:`passivearm.model.armfile.arm_text`) to path, atomically."""
    path = Path(path)
    _, text = arm_text(arm)
    atomic_write(path, lambda f: f.write(text))
    return path


def check_times(t) -> None:
    """:class:`ConfigError` unless the sample times ``t`` (N,) s are finite and increase
    strictly (the filter and the differences need a time step dt > 0)."""
    t = np.asarray(t, float)
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise ConfigError("the data's times are not finite (NaN or inf); every row needs a "
                          "time in s")
    step = np.diff(t)
    if step.size and not np.all(step > 0):
        k = int(np.argmax(~(step > 0)))
        what = "repeats" if step[k] == 0 else "goes back"
        raise ConfigError(f"the data's time {what} from sample {k} to {k + 1} (t = {t[k]:g} "
                          f"s, then {t[k + 1]:g} s); times must increase strictly: sort the "
                          "rows by time and drop repeated ones")


def derivatives(t, q, *, cutoff: float, order: int = 4):
    """(q_f, qd, qdd) (N, n) by the zero-phase Butterworth filter and central differences;
    :class:`ConfigError` for times that do not increase (:func:`check_times`)."""
    check_times(t)
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    if not (0 < cutoff < fs / 2):
        raise ConfigError(f"cutoff {cutoff} Hz must lie between 0 and the Nyquist frequency "
                          f"{fs / 2:g} Hz of the data")
    b, a = butter(order, cutoff / (fs / 2))
    qf = filtfilt(b, a, q, axis=0)
    qd = np.gradient(qf, dt, axis=0)
    qdd = np.gradient(qd, dt, axis=0)
    return qf, qd, qdd, (b, a)


def identify(data, arm, *, friction: bool = True, cutoff: float = 5.0, order: int = 4,
             decimate: int = 4, guard: float | None = None, exclude=None, prior=None,
             min_speed: float = 0.02) -> Identification:
    """Identify the base parameters of ``arm``'s model from ``data`` (module doc).

    Parameters
    ----------
    data : a :class:`Record`, a :class:`~passivearm.sim.SimResult` or a data file path
        (:func:`load_record`).
    arm : the model whose kinematics, actuation and names are known; its dynamic parameters
        are the prior for the parts the data cannot identify.
    friction : identify viscous and Coulomb friction per joint.
    cutoff : Hz, zero-phase low-pass corner (about ten times the excitation's highest
        harmonic; lower cuts the noise of qdd, which biases the passive links' parameters
        down).  order : Butterworth order.
    decimate : use every k-th sample.  guard : s dropped around brake changes and at the ends,
        where the filter smears a kink of q; default 2.5 / cutoff (2.5 of its periods).
    exclude : standard parameter names known to be zero; default the rotor inertia of every
        passive joint (it has no motor).
    prior : the arm whose parameters fill the unidentifiable parts (default ``arm``).
    min_speed : rad/s; with friction, drop samples where an active joint moves slower
        (where sgn(qd) is unreliable); 0 keeps all.

    Raises ConfigError for data that does not fit the arm, ModelError if the data does not
    excite the base parameters (rank-deficient regressor).
    """
    if isinstance(data, (str, Path)):
        data = load_record(data, arm)
    elif not isinstance(data, Record):
        data = record_from_result(data)
    n, r = arm.n, arm.actuation.r
    if tuple(data.joint_names) != tuple(arm.joint_names):
        raise ConfigError(f"the data's joints {list(data.joint_names)} are not the arm's "
                          f"{list(arm.joint_names)}")
    if data.tau.ndim != 2 or data.tau.shape[1] != r:
        raise ConfigError(f"the data has {data.tau.shape[-1] if data.tau.ndim else 0} torque "
                          f"columns; the arm has {r} motors")
    if data.t.size < 50:
        raise ConfigError(f"the data has {data.t.size} samples; identification needs a long "
                          "excitation (thousands of samples)")
    check_times(data.t)
    if not (np.all(np.isfinite(data.q)) and np.all(np.isfinite(data.tau))):
        raise ConfigError("the data has non-finite positions or torques")
    reg = regressor(prior if prior is not None else arm, friction=friction)
    reg = Regressor(arm, reg.names, reg.values, reg.kind, reg.friction)
    if exclude is None:
        exclude = [f"J[{arm.joint_names[i]}]" for i in arm.actuation.passive]
    base = base_parameters(reg, exclude=exclude)
    qf, qd, qdd, (b, a) = derivatives(data.t, data.q, cutoff=cutoff, order=order)
    # the torque tau_k is held over [t_k, t_k+1): the central-difference acceleration at t_k
    # sees the mean of tau_k-1 and tau_k
    tau_mid = data.tau.copy()
    tau_mid[1:] = 0.5 * (data.tau[1:] + data.tau[:-1])
    tauf = filtfilt(b, a, tau_mid, axis=0)
    t = data.t
    if guard is None:
        guard = 2.5 / cutoff
    ok = (t >= t[0] + guard) & (t <= t[-1] - guard)
    change = np.flatnonzero(np.any(data.locked[1:] != data.locked[:-1], axis=1)) + 1
    for k in change:
        ok &= np.abs(t - t[k]) > guard
    if min_speed > 0 and friction:
        ok &= np.all(np.abs(qd[:, list(arm.actuation.active)]) >= min_speed, axis=1)
    idx = np.flatnonzero(ok)[::max(1, int(decimate))]
    if idx.size < 10:
        raise ConfigError("too few samples left after dropping the ends and brake changes")
    passive = np.array(arm.actuation.passive, dtype=np.int64)
    active = np.array(arm.actuation.active, dtype=np.int64)
    rowsY, rowsz = [], []
    for k in idx:
        Y = reg.evaluate(qf[k], qd[k], qdd[k])
        Yb = Y[:, base.keep]  # Y pi = Y_B beta: the dependent columns are Y_B K
        tau_full = np.zeros(n)
        tau_full[active] = tauf[k]
        for i in range(n):
            if i in passive and data.locked[k, i]:
                continue
            rowsY.append(Yb[i])
            rowsz.append(tau_full[i])
    A = np.array(rowsY)
    z = np.array(rowsz)
    Aw, zw = A, z
    scale = np.linalg.norm(Aw, axis=0)
    if np.any(scale == 0):
        dead = [base.names[i] for i in np.flatnonzero(scale == 0)]
        raise ModelError(f"the data does not excite {dead}; plan an excitation that moves "
                         "every joint (passivearm.ident.excitation)")
    cond = float(np.linalg.cond(Aw / scale))
    beta, *_ = np.linalg.lstsq(Aw, zw, rcond=None)
    res = Aw @ beta - zw
    dof = max(1, zw.size - beta.size)
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.inv(Aw.T @ Aw)
    se = np.sqrt(np.diag(cov))
    residual = float(np.linalg.norm(A @ beta - z)) / max(float(np.linalg.norm(z)), 1e-300)
    prior_pi = (regressor(prior, friction=friction).values if prior is not None
                else reg.values)
    pi = base.realise(beta, prior_pi)
    if reg.kind == "planar":
        arm_id = planar_from_standard(arm, pi, reg.names)
    else:
        arm_id = urdf_from_standard(arm, pi, reg.names)
    return Identification(base.names, beta, se, cond, residual, int(z.size), base, reg, pi,
                          arm_id, info={"cutoff_hz": cutoff, "samples": int(idx.size),
                                        "decimate": int(decimate), "guard_s": guard})


__all__ = ["Identification", "Record", "derivatives", "identify", "load_record",
           "record_from_result", "save_arm"]
