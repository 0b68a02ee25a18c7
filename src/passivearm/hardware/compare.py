"""A run against another of the same scenario (hardware against simulation):
:func:`compare_runs`.

    d_i(t) = a_i(t) - b_i(t),   on a's samples t in the overlap of both time spans, b
             linearly interpolated there

for every joint angle and velocity (rad, rad/s), every motor torque (N m) and every
coordinate both runs logged (m or rad), summarized as the RMS and the largest |d_i| and the
time of the largest.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from passivearm.errors import ConfigError
from passivearm.sim.result import coordinate_unit


@dataclass
class RunComparison:
    """Differences of run ``a`` minus run ``b`` (module doc).

    Attributes
    ----------
    t : (N,) s, the common samples.  names : signal names (``q.phi``, ``qd.phi``,
    ``tau.phi``, ``y``, ...).  units : their units.  diff : (N, k) a - b.  a, b : (N, k) the
    signals.  rms, max_abs : (k,).  t_max : (k,) s where |d| is largest.  labels : the two
    runs' names.
    """

    t: np.ndarray
    names: tuple
    units: tuple
    a: np.ndarray
    b: np.ndarray
    diff: np.ndarray
    rms: np.ndarray
    max_abs: np.ndarray
    t_max: np.ndarray
    labels: tuple = ("a", "b")
    meta: dict = field(default_factory=dict)

    def summary(self) -> str:
        """One line per signal: RMS and largest difference with its time."""
        rows = [f"{self.labels[0]} - {self.labels[1]} over t = {self.t[0]:.3f} .. "
                f"{self.t[-1]:.3f} s ({self.t.size} samples):"]
        for i, n in enumerate(self.names):
            rows.append(f"  {n:12s} RMS {self.rms[i]:.4g} {self.units[i]}, max "
                        f"{self.max_abs[i]:.4g} {self.units[i]} at t = {self.t_max[i]:.3f} s")
        return "\n".join(rows)

    def as_dict(self) -> dict:
        return {"labels": list(self.labels), "t0": float(self.t[0]), "t1": float(self.t[-1]),
                "samples": int(self.t.size),
                "signals": {n: {"unit": u, "rms": float(r), "max_abs": float(m),
                                "t_max": float(tm)}
                            for n, u, r, m, tm in zip(self.names, self.units, self.rms,
                                                      self.max_abs, self.t_max, strict=True)}}


def compare_runs(a, b, *, labels=("run", "sim")) -> RunComparison:
    """The differences a - b of two :class:`~passivearm.sim.SimResult` of one arm (module
    doc); :class:`ConfigError` if their joints differ or their times do not overlap."""
    if tuple(a.joint_names) != tuple(b.joint_names):
        raise ConfigError(f"the runs are of different arms (joints {list(a.joint_names)} and "
                          f"{list(b.joint_names)}); compare runs of the same scenario")
    if a.t.size < 2 or b.t.size < 2:
        raise ConfigError("each run needs at least two samples to compare")
    t0, t1 = max(a.t[0], b.t[0]), min(a.t[-1], b.t[-1])
    keep = (a.t >= t0 - 1e-12) & (a.t <= t1 + 1e-12)
    if keep.sum() < 2:
        raise ConfigError(f"the runs do not overlap in time ({labels[0]} {a.t[0]:.3g}.."
                          f"{a.t[-1]:.3g} s, {labels[1]} {b.t[0]:.3g}..{b.t[-1]:.3g} s)")
    t = a.t[keep]
    names, units, A, B = [], [], [], []
    kinds = a.joint_kinds or ("hinge",) * len(a.joint_names)

    def add(name, unit, va, vb_t, vb):
        names.append(name)
        units.append(unit)
        A.append(va[keep])
        B.append(np.interp(t, vb_t, vb))

    for i, j in enumerate(a.joint_names):
        lin = kinds[i] == "slide"
        add(f"q.{j}", "m" if lin else "rad", a.q[:, i], b.t, b.q[:, i])
    for i, j in enumerate(a.joint_names):
        lin = kinds[i] == "slide"
        add(f"qd.{j}", "m/s" if lin else "rad/s", a.qd[:, i], b.t, b.qd[:, i])
    if a.tau.shape[1] == b.tau.shape[1]:
        act = a.active if len(a.active) == a.tau.shape[1] else range(a.tau.shape[1])
        for k, i in enumerate(act):
            add(f"tau.{a.joint_names[i]}", "N m", a.tau[:, k], b.t, b.tau[:, k])
    for c in a.coord_names:
        if c in b.coord_names:
            add(c, coordinate_unit(c), a.coord(c), b.t, b.coord(c))
    Am, Bm = np.column_stack(A), np.column_stack(B)
    D = Am - Bm
    absd = np.abs(D)
    k = np.argmax(absd, axis=0)
    return RunComparison(t=t, names=tuple(names), units=tuple(units), a=Am, b=Bm, diff=D,
                         rms=np.sqrt(np.mean(D ** 2, axis=0)), max_abs=absd.max(axis=0),
                         t_max=t[k], labels=tuple(labels))
