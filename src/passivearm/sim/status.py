"""Honest run results: did the run achieve its task, and what happened on the way.

Every :class:`~passivearm.sim.result.SimResult` made by :func:`~passivearm.sim.simulate`,
:func:`~passivearm.sim.mujoco_engine.simulate_mujoco`, :func:`~passivearm.sim.rollout.rollout`
and :func:`~passivearm.motion.goto` carries ``result.status``, a :class:`RunStatus` computed
by :func:`assess` from what the run logged (also on the ``result`` attached to an exception).

The task of a run with controlled coordinates y and a reference y_d is to keep

    |e_i(t)| = |y_d,i(t) - y_i(t)| <= band_i     for every t >= t_settle, every i

with, by default (docs/failed-motor.md),

    band_i   = max(1 mm or 0.01 rad, 0.02 |y_d,i(t_end) - y_i(0)|)     (units of y_i)
    t_settle = min(8 / omega, duration / 2),  omega = K_v / 3 of the PID gains (the pole of
               the critically damped error equation, docs/method.md eq 10), 1 s if unknown.

Events (:class:`Event`, each with the first time it happened and what it concerns):

==================== ===================================================================
``tracking_lost``    |e_i| > band_i at some t >= t_settle (coordinate, worst error, band);
                     ``recovered`` when the error is back in the band over the last
                     max(0.2 duration, 0.2 s) and at the end (the task then still counts as
                     achieved, late)
``torque_saturated`` a motor's torque was clipped at its limit (joint, limit, fraction of
                     samples clipped, first time)
``joint_limit``      a joint reached its range's stop: q within :data:`LIMIT_TOL` of the
                     file's lower or upper bound or beyond it at a sample, or a hit the
                     engine saw between samples (the built-in engine's stop, MuJoCo's limit
                     constraint); with the joint, whether it is passive, the side, the first
                     time and the speed at it (rad/s or m/s). The task is then NOT achieved:
                     on a real arm a stop reached at speed is a collision
``free_motion``      the free (passive, unlocked) joint's motion grows over the run: its peak
                     speed over the last quarter of a hold is more than
                     :data:`GROWTH_FACTOR` times that over the quarter before and over the
                     first half (so a slow swing starting from rest is not growth), and
                     above :data:`GROWTH_FLOOR` (:func:`free_motion_growth`); NOT achieved
``brake_slip``       a joint moved while its brake was engaged, by more than
                     :data:`SLIP_TOL` (joint, slipped angle, first time); NOT achieved
``singularity_near`` |mu| < ``measure_warn`` (default 1e-2; the law is exact but the
                     torque grows like 1 / |mu|)
``singular``         the run stopped at a dynamic singularity (policy ``"raise"``)
``diverged``         the run stopped on a non-finite state or torque, or MuJoCo's bad-state
                     warning
``goal_missed``      a point-to-point move (``goto``) ended away from its goal or not at rest
==================== ===================================================================

A run on hardware (:func:`passivearm.hardware.rig.run_hardware`) adds ``overrun``,
``answer_missed`` and its safety stops (``motor_lost``, ``joint_range``, ``velocity_limit``,
``torque_limit``, ``interrupted``, ``bus_error``; docs/hardware.md), each with a ``message``,
and the statuses ``motor_lost``, ``safety_stop`` and ``interrupted`` (never achieved).

``status`` is ``"achieved"`` (the task held; events may still be listed, for example a
transient saturation), ``"tracking_lost"``, ``"joint_limit"`` (a stop reached),
``"free_motion"`` (the free motion grows), ``"brake_slip"``, ``"singular"``,
``"diverged"``, or ``"ran"`` for a run without a task (a plain torque function; ``achieved``
is then True unless it stopped or reached a stop). ``achieved`` is False whenever the run
stopped early, left the band after settling, reached a joint's stop, let the free motion grow
or let a brake slip: a run never reads as a success far from its target or against a stop.
Precedence when several apply: a brake slip (the cause, which the controller, believing the
joint held, then meets as a singularity), the run stopping (singular, diverged), a stop
reached, the free motion growing, tracking lost.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from passivearm.errors import DynamicSingularityError
from passivearm.model.base import joint_units

#: default tracking band floors: positions (m) and angles (rad)
BAND_M = 1e-3
BAND_RAD = 1e-2
#: default fraction of the step size added to the band
BAND_FRACTION = 0.02
#: a run that left the band after t_settle still achieves its task when the error is back in
#: the band over the last max(HOLD_FRACTION * duration, HOLD_MIN) s and at the end
HOLD_FRACTION = 0.2
HOLD_MIN = 0.2
#: default |mu| below which a singularity_near event is recorded
MEASURE_WARN = 1e-2
#: a joint within this distance of its range's bound has reached the stop (rad or m)
LIMIT_TOL = 1e-6
#: the free motion grows when the peak speed of the last quarter of the run exceeds
#: GROWTH_FACTOR x that of the quarter before, and GROWTH_FLOOR (rad/s or m/s)
GROWTH_FACTOR = 1.5
GROWTH_FLOOR = 1e-2
#: a braked joint that moved more than this has slipped (rad or m)
SLIP_TOL = 1e-4

STATUSES = ("achieved", "tracking_lost", "joint_limit", "free_motion", "brake_slip",
            "singular", "diverged", "ran", "goal_missed", "motor_lost", "safety_stop",
            "interrupted")


@dataclass(frozen=True)
class Event:
    """Something that matters about a run: ``kind`` (module doc), the first time ``t`` (s)
    it happened, and ``detail`` (names and values in SI units)."""

    kind: str
    t: float
    detail: dict = field(default_factory=dict)

    def __str__(self) -> str:
        d = self.detail
        if self.kind == "tracking_lost" and d.get("recovered"):
            # not a loss: the coordinate was late into its band and stayed in it
            return (f"settled late: {d['coordinate']} outside its band {d['band']:.3g} "
                    f"{d['unit']} from t = {self.t:.3f} s (off by up to {d['max_error']:.3g} "
                    f"{d['unit']}), in it from t = {d['back_in_band_at']:.3f} s on (final "
                    f"error {d['final_error']:.3g} {d['unit']})")
        if self.kind == "tracking_lost":
            return (f"tracking lost at t = {self.t:.3f} s: {d['coordinate']} off by "
                    f"{d['max_error']:.3g} {d['unit']} (band {d['band']:.3g} {d['unit']}, final "
                    f"error {d['final_error']:.3g} {d['unit']})")
        if self.kind == "torque_saturated":
            return (f"torque saturated from t = {self.t:.3f} s: {d['joint']} at its limit "
                    f"{d['limit']:.4g} N m in {100 * d['fraction']:.1f} % of the samples")
        if self.kind == "joint_limit":
            where = f" at t = {self.t:.3f} s" if np.isfinite(self.t) else ""
            who = "passive joint" if d.get("passive") else "joint"
            speed = d.get("speed", float("nan"))
            at = f" at {speed:.3g} {d.get('unit', 'rad')}/s" if np.isfinite(speed) else ""
            side = f" {d['side']} stop ({d['stop']:.4g} {d.get('unit', 'rad')})" \
                if "side" in d else " stop"
            return f"{who} {d['joint']} reached its{side}{where}{at} ({d['how']})"
        if self.kind == "free_motion":
            return (f"free motion of {d['joint']} grows from t = {self.t:.3f} s: peak speed "
                    f"{d['peak_before']:.3g} -> {d['peak_last']:.3g} {d['unit']}/s over the last "
                    f"two quarters of the run (growth rate {d['rate']:.3g} 1/s)")
        if self.kind == "brake_slip":
            return (f"brake slipped at t = {self.t:.3f} s: {d['joint']} moved "
                    f"{d['slipped']:.3g} {d['unit']} while braked (tolerance "
                    f"{d['tol']:.3g} {d['unit']})")
        if self.kind == "singularity_near":
            return (f"singularity approached at t = {self.t:.3f} s: |mu| down to "
                    f"{d['min_measure']:.3g} (warning below {d['below']:.3g})")
        if self.kind == "singular":
            return f"stopped at t = {self.t:.3f} s by a dynamic singularity: {d['message']}"
        if self.kind == "goal_missed":
            return (f"goal missed: tip {d['tip_error_m']:.3g} m from the goal (tol "
                    f"{d['tol_m']:.3g} m), joints up to {d['max_speed']:.3g} rad/s at the end")
        if self.kind == "diverged":
            return f"diverged at t = {self.t:.3f} s: {d['message']}"
        if "message" in d:  # the hardware loop's events (passivearm.hardware.rig)
            where = f" at t = {self.t:.3f} s" if np.isfinite(self.t) else ""
            return f"{self.kind.replace('_', ' ')}{where}: {d['message']}"
        return f"{self.kind} at t = {self.t:.3f} s: {d}"

    def as_dict(self) -> dict:
        return {"kind": self.kind, "t": float(self.t), **self.detail}


@dataclass(frozen=True)
class RunStatus:
    """The verdict on a run (module doc).

    Attributes
    ----------
    status : one of :data:`STATUSES`.  achieved : bool.  events : tuple of :class:`Event`.
    final_error : (k,) |y_d - y| of the controlled coordinates at the last sample.
    band : (k,) the tracking band used.  t_settle : s.  message : one line.
    """

    status: str
    achieved: bool
    events: tuple = ()
    final_error: tuple = ()
    band: tuple = ()
    t_settle: float = float("nan")
    message: str = ""

    def kinds(self) -> set[str]:
        """The kinds of events that happened."""
        return {e.kind for e in self.events}

    def summary(self) -> str:
        """The message and one line per event."""
        return "\n".join([self.message] + [f"  - {e}" for e in self.events])

    def as_dict(self) -> dict:
        return {"status": self.status, "achieved": self.achieved, "message": self.message,
                "final_error": list(self.final_error), "band": list(self.band),
                "t_settle": self.t_settle, "events": [e.as_dict() for e in self.events]}

    @classmethod
    def from_dict(cls, d: dict) -> RunStatus:
        evs = tuple(Event(e["kind"], float(e["t"]),
                          {k: v for k, v in e.items() if k not in ("kind", "t")})
                    for e in d.get("events", ()))
        return cls(d["status"], bool(d["achieved"]), evs, tuple(d.get("final_error", ())),
                   tuple(d.get("band", ())), float(d.get("t_settle", np.nan)),
                   d.get("message", ""))


def coordinate_unit(name: str) -> str:
    """'m' for position components (x, y, z, r and frame.x/y/z), 'rad' otherwise (the
    verdicts' and SimResult's CSV headers' unit)."""
    return "m" if name.rsplit(".", 1)[-1] in ("x", "y", "z", "r") else "rad"


def default_settle_time(controller, duration: float) -> float:
    """t_settle of the module doc: min(8 / omega, duration / 2), omega = K_v / 3."""
    g = getattr(controller, "gains", None)
    omega = np.nan
    if g is not None:
        kv = np.asarray(getattr(g, "kv", np.nan), float)
        if kv.size and np.all(np.isfinite(kv)) and np.min(kv) > 0:
            omega = float(np.min(kv)) / 3.0
    base = 8.0 / omega if np.isfinite(omega) else 1.0
    return float(min(base, 0.5 * duration))


def assess(result, *, torque_limit=None, joint_limits=None, band=None,
           t_settle: float | None = None, measure_warn: float = MEASURE_WARN,
           error: BaseException | None = None, controlled_values=None,
           limits_engaged=None) -> RunStatus:
    """The :class:`RunStatus` of ``result`` (module doc).

    Parameters
    ----------
    result : SimResult (the whole run, or the part before ``error``).
    torque_limit : (r,) N m, the motors' limits (inf for none); default none.
    joint_limits : (n, 2) file ranges [lower, upper] (rad or m, +-inf for none); default none.
    band : scalar or (k,) tracking band in the units of each controlled coordinate.
    t_settle : s; default ``result.meta["t_settle"]`` or min(1 s, duration / 2).
    measure_warn : |mu| below which a ``singularity_near`` event is recorded.
    error : the exception that stopped the run, if any.
    controlled_values : (N, k) y at each sample; default the logged coordinates of the same
        names (``result.coord``).
    limits_engaged : {joint index: first time s} of MuJoCo's limit constraints; default
        ``result.meta["joint_limits_engaged"]`` (names, no time).
    """
    events: list[Event] = []
    t = np.asarray(result.t, float)
    N = t.size
    duration = float(result.meta.get("duration", t[-1] if N else 0.0))
    ctrl = tuple(result.controlled)
    has_task = bool(ctrl) and N > 0 and np.isfinite(result.ref).all()
    if t_settle is None:
        t_settle = float(result.meta.get("t_settle", min(1.0, 0.5 * duration)))
    final_error: tuple[float, ...] = ()
    bands: tuple[float, ...] = ()
    lost = False
    if has_task:
        if controlled_values is None:
            try:
                Y = np.column_stack([result.coord(c) for c in ctrl])
            except Exception:
                Y = None
        else:
            Y = np.asarray(controlled_values, float).reshape(N, len(ctrl))
        if Y is not None:
            E = np.abs(result.ref - Y)
            if band is None:
                floor = np.array([BAND_M if coordinate_unit(c) == "m" else BAND_RAD
                                  for c in ctrl])
                step = np.abs(result.ref[-1] - Y[0])
                bnd = np.maximum(floor, BAND_FRACTION * step)
            else:
                bnd = np.broadcast_to(np.asarray(band, float), (len(ctrl),)).copy()
            final_error = tuple(float(x) for x in E[-1])
            bands = tuple(float(x) for x in bnd)
            after = t >= t_settle - 1e-12
            bad = (E > bnd) & after[:, None]
            hold = max(HOLD_FRACTION * duration, HOLD_MIN)
            tail = t >= max(t_settle, t[-1] - hold) - 1e-12
            if bad.any() or (error is None and np.any(E[-1] > bnd)):
                i = int(np.argmax(np.max(np.where(after[:, None], E / bnd, 0.0), axis=0)))
                ks = np.flatnonzero(bad[:, i])
                k0 = int(ks[0]) if ks.size else N - 1
                recovered = bool(not np.any(bad[tail]) and np.all(E[-1] <= bnd)
                                 and t[-1] >= t_settle)
                lost = not recovered
                bk = np.flatnonzero(bad.any(axis=1))
                events.append(Event("tracking_lost", float(t[k0]), {
                    "coordinate": ctrl[i], "unit": coordinate_unit(ctrl[i]),
                    "max_error": float(E[after, i].max()) if after.any() else float(E[-1, i]),
                    "final_error": float(E[-1, i]), "band": float(bnd[i]),
                    "t_settle": float(t_settle), "recovered": recovered,
                    "back_in_band_at": float(t[bk[-1] + 1]) if recovered else float("nan")}))
        else:
            has_task = False
    if torque_limit is not None and N and result.tau.size:
        lim = np.broadcast_to(np.asarray(torque_limit, float), (result.tau.shape[1],))
        names = result.meta.get("active_joints") or [f"motor {i}" for i in range(lim.size)]
        for i in range(lim.size):
            if not np.isfinite(lim[i]):
                continue
            sat = np.abs(result.tau[:, i]) >= lim[i] * (1 - 1e-12)
            if sat.any():
                events.append(Event("torque_saturated", float(t[np.argmax(sat)]), {
                    "joint": names[i], "limit": float(lim[i]),
                    "fraction": float(sat.mean())}))
    jn = list(result.joint_names)
    passive = _passive_joints(result)
    kinds = tuple(result.joint_kinds) or ("hinge",) * len(jn)
    events += stop_events(result, joint_limits, limits_engaged, passive, kinds)
    events += slip_events(result, kinds)
    if has_task and N:
        events += growth_events(result, passive, kinds)
    if N and np.isfinite(result.measure).any():
        a = np.abs(result.measure)
        low = np.isfinite(a) & (a < measure_warn)
        if low.any():
            events.append(Event("singularity_near", float(t[np.argmax(low)]), {
                "min_measure": float(np.nanmin(a)), "below": float(measure_warn)}))
    status = "achieved" if has_task else "ran"
    t_end = float(t[-1]) if N else 0.0
    found = {e.kind for e in events}
    if error is not None:
        msg = " ".join(str(error).split())
        if isinstance(error, DynamicSingularityError):
            status = "singular"
            events.append(Event("singular", t_end, {"message": msg,
                                                    "measure": float(error.measure)}))
        else:
            status = "diverged"
            events.append(Event("diverged", t_end, {"message": msg}))
    elif "joint_limit" in found:
        status = "joint_limit"
    elif "free_motion" in found:
        status = "free_motion"
    elif lost:
        status = "tracking_lost"
    if "brake_slip" in found:
        status = "brake_slip"
    events.sort(key=lambda e: (not np.isfinite(e.t), e.t))
    achieved = status in ("achieved", "ran")
    if status == "achieved":
        # from when every controlled coordinate is in its band: t_settle, or later where a
        # coordinate settled late (its tracking_lost event, recovered)
        t_in = max([t_settle] + [e.detail["back_in_band_at"] for e in events
                                 if e.kind == "tracking_lost" and e.detail.get("recovered")])
        message = (f"task achieved: {', '.join(ctrl)} within the band "
                   f"{_fmt(bands, ctrl)} from t = {t_in:.3g} s to {t_end:.3g} s")
    elif status == "ran":
        message = f"ran {t_end:.3g} s (no controlled coordinates to assess)"
    elif status == "tracking_lost":
        message = (f"task NOT achieved: tracking lost; final error {_fmt(final_error, ctrl)} "
                   f"against the band {_fmt(bands, ctrl)}")
    elif status in ("joint_limit", "free_motion", "brake_slip"):
        first = next(e for e in events if e.kind == status)  # events: sorted above
        message = f"{'task' if has_task else 'run'} NOT achieved: {first}"
    else:
        how = {"singular": "stopped at a dynamic singularity",
               "diverged": "diverged (a state or torque not finite)"}.get(
                   status, status.replace("_", " "))
        message = f"task NOT achieved: the run {how} at t = {t_end:.3g} s"
    if events and status != "achieved":
        message += f" ({len(events)} event(s))"
    elif events:
        message += f", with {len(events)} event(s)"
    return RunStatus(status, achieved, tuple(events), final_error, bands, float(t_settle),
                     message)


def _passive_joints(result) -> tuple:
    """Indices of the joints without a motor (from ``result.active``; none if unknown)."""
    n = len(result.joint_names)
    act = tuple(result.active)
    if not act:
        return ()
    return tuple(j for j in range(n) if j not in act)


def stop_events(result, joint_limits, limits_engaged, passive, kinds) -> list[Event]:
    """One ``joint_limit`` event per joint that reached a stop of its range (module doc):
    from the arrays (q within :data:`LIMIT_TOL` of a finite bound, or beyond it) and from the
    hits the engine recorded between samples (``result.meta["joint_stops"]``: the built-in
    engine's and MuJoCo's, with the speed at the hit; MuJoCo's ``limits_engaged`` times),
    the earliest of them. The speed is the engine's at the hit, else |qd| at the sample
    before the stop was first seen."""
    t = np.asarray(result.t, float)
    N = t.size
    jn = list(result.joint_names)
    found: dict[int, dict] = {}

    def note(j, tj, speed, side, stop, how):
        old = found.get(j)  # the engine's hits first: an array sample replaces one if earlier
        if old is None or tj < old["t"] - 1e-12:
            found[j] = {"t": float(tj), "speed": float(speed), "side": side,
                        "stop": float(stop), "how": how}
        elif not np.isfinite(old["speed"]) and np.isfinite(speed):
            old["speed"] = float(speed)

    L = None if joint_limits is None else np.asarray(joint_limits, float)
    for h in result.meta.get("joint_stops", []) or []:
        j = jn.index(h["joint"]) if h["joint"] in jn else None
        if j is None:
            continue
        stop = h.get("stop", np.nan if L is None else L[j, 0 if h.get("side") == "lower"
                                                         else 1])
        note(j, float(h["t"]), float(h.get("speed", np.nan)), h.get("side", "?"), stop,
             h.get("how", "the engine's stop engaged"))
    if L is not None and N:
        q = np.asarray(result.q, float)
        lo_hit = q <= L[:, 0] + LIMIT_TOL
        hi_hit = q >= L[:, 1] - LIMIT_TOL
        for j in np.flatnonzero((lo_hit | hi_hit).any(axis=0)).tolist():
            k0 = int(np.argmax(lo_hit[:, j] | hi_hit[:, j]))
            side = "lower" if lo_hit[k0, j] else "upper"
            stop = L[j, 0] if side == "lower" else L[j, 1]
            speed = abs(float(result.qd[max(k0 - 1, 0), j]))
            beyond = abs(q[k0, j] - stop) > LIMIT_TOL
            how = (f"q = {q[k0, j]:.4g}, beyond the range [{L[j, 0]:.4g}, {L[j, 1]:.4g}]"
                   if beyond else f"at the range's bound of [{L[j, 0]:.4g}, {L[j, 1]:.4g}]")
            note(j, t[k0], speed, side, stop, how)
    if limits_engaged is None:
        named = [n for n in result.meta.get("joint_limits_engaged", []) or [] if n in jn]
        for name in named:
            j = jn.index(name)
            if j not in found:
                note(j, np.nan, np.nan, "?", np.nan, "MuJoCo's limit constraint engaged")
    else:
        for j, tj in limits_engaged.items():
            note(int(j), float(tj), np.nan, "?", np.nan, "MuJoCo's limit constraint engaged")
    out = []
    for j, f in found.items():
        d = {"joint": jn[j], "passive": j in passive, "unit": joint_units(kinds[j])[0],
             "speed": f["speed"], "how": f["how"]}
        if f["side"] in ("lower", "upper"):
            d["side"], d["stop"] = f["side"], f["stop"]
        out.append(Event("joint_limit", f["t"], d))
    return out


def slip_events(result, kinds) -> list[Event]:
    """One ``brake_slip`` event per joint that moved more than :data:`SLIP_TOL` while its
    brake was engaged (``result.locked``): the slipped angle is the largest |q_i(t) -
    q_i(t_lock)| over any interval the brake was engaged, t the first sample beyond it."""
    L = np.asarray(result.locked, bool)
    q = np.asarray(result.q, float)
    t = np.asarray(result.t, float)
    out: list[Event] = []
    if L.size == 0 or not L.any():
        return out
    for j in np.flatnonzero(L.any(axis=0)):
        lk = L[:, j]
        start = np.flatnonzero(lk & ~np.r_[False, lk[:-1]])
        worst, t0 = 0.0, np.nan
        for k in start:
            end = k + int(np.argmin(lk[k:])) if not lk[k:].all() else lk.size
            dev = np.abs(q[k:end, j] - q[k, j])
            m = float(dev.max()) if dev.size else 0.0
            if m > SLIP_TOL and not np.isfinite(t0):
                t0 = float(t[k + int(np.argmax(dev > SLIP_TOL))])
            worst = max(worst, m)
        if worst > SLIP_TOL:
            out.append(Event("brake_slip", t0, {
                "joint": result.joint_names[j], "slipped": worst,
                "unit": joint_units(kinds[j])[0], "tol": SLIP_TOL}))
    return out


def free_motion_growth(t, qd) -> tuple[float, float, float, float]:
    """(peak_before, peak_last, rate, peak_first_half): max |qd| (rad/s or m/s) over the
    third and the last quarter of the run t (N,) s, qd (N,), rate = ln(peak_last /
    peak_before) / (T / 4) (1/s), the growth rate of the free motion (module doc), and max
    |qd| over the first half; NaN for a run of fewer than 8 samples."""
    t = np.asarray(t, float)
    v = np.abs(np.asarray(qd, float))
    if t.size < 8 or not np.all(np.isfinite(v)):
        return np.nan, np.nan, np.nan, np.nan
    t0, T = t[0], t[-1] - t[0]
    third = (t >= t0 + 0.5 * T) & (t < t0 + 0.75 * T)
    last = t >= t0 + 0.75 * T
    first = t < t0 + 0.5 * T
    if not third.any() or not last.any() or not first.any():
        return np.nan, np.nan, np.nan, np.nan
    a, b = float(v[third].max()), float(v[last].max())
    rate = np.log(max(b, 1e-300) / max(a, 1e-300)) / (0.25 * T) if T > 0 else np.nan
    return a, b, float(rate), float(v[first].max())


def growth_events(result, passive, kinds) -> list[Event]:
    """A ``free_motion`` event per passive joint, free over the last half of a run whose
    reference is at rest over that half (a hold), whose peak speed grew
    (:func:`free_motion_growth`, :data:`GROWTH_FACTOR`, :data:`GROWTH_FLOOR`)."""
    out: list[Event] = []
    t = np.asarray(result.t, float)
    if t.size < 8:
        return out
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    L = np.asarray(result.locked, bool)
    ref = np.asarray(result.ref, float)
    if ref.size and not (np.all(np.isfinite(ref[half]))
                         and np.all(np.ptp(ref[half], axis=0) <= 1e-12)):
        return out  # the reference still moves: the free joint may be meant to
    for j in passive:
        if L.size and L[half, j].any():
            continue
        a, b, rate, h1 = free_motion_growth(t, result.qd[:, j])
        if (np.isfinite(rate) and b > GROWTH_FLOOR and b > GROWTH_FACTOR * a
                and b > GROWTH_FACTOR * h1):
            k = int(np.flatnonzero(t >= t[0] + 0.75 * (t[-1] - t[0]))[0])
            out.append(Event("free_motion", float(t[k]), {
                "joint": result.joint_names[j], "unit": joint_units(kinds[j])[0],
                "peak_before": a, "peak_last": b, "rate": rate}))
    return out


def _fmt(v, names=None) -> str:
    """``[0.108 m, 0.01 rad]``: values with the units of the coordinates ``names``."""
    units = [""] * len(v) if names is None else [f" {coordinate_unit(c)}" for c in names]
    return "[" + ", ".join(f"{x:.3g}{u}" for x, u in zip(v, units, strict=True)) + "]"


__all__ = ["BAND_FRACTION", "BAND_M", "BAND_RAD", "GROWTH_FACTOR", "GROWTH_FLOOR",
           "LIMIT_TOL", "MEASURE_WARN", "SLIP_TOL", "STATUSES", "Event", "RunStatus", "assess",
           "coordinate_unit", "default_settle_time", "free_motion_growth", "growth_events",
           "slip_events", "stop_events"]
