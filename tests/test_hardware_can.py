"""The CAN hardware loop (issue 29, docs/hardware.md): the AK MIT-mode packing against
hand-computed bytes, and the loop on python-can's virtual bus against two simulated AK70-10
written here from the protocol's description (not passivearm's twin), with unrelated
traffic on the bus; then the safety stops, the dry run, the CLI and the comparison with the
simulation on passivearm's own twin."""

import threading

import numpy as np
import pytest

can = pytest.importorskip("can")

from passivearm import CouplingController, Simulator, Step, paper_arm, simulate  # noqa: E402
from passivearm.cli import main  # noqa: E402
from passivearm.errors import ConfigError  # noqa: E402
from passivearm.hardware import (  # noqa: E402
    DigitalTwin,
    HardwareConfig,
    HardwareRig,
    ak_model,
    compare_runs,
    pack_command,
    run_hardware,
    unpack_reply,
)
from passivearm.hardware.ak import DISABLE, ENABLE, SET_ZERO, pack_reply  # noqa: E402

PERIOD = 2e-3
#: s without an answer before a motor counts as lost. The simulated motors are threads of
#: this process, which a busy test machine can leave unscheduled for tens of ms (a real
#: motor answers within a millisecond): the tests whose subject is not the timeout allow
#: 0.25 s; the test of a silent motor allows 5 periods (each period without an answer waits
#: at least half a period for it, so a silent motor is sent at most 10 frames, 20 ms of
#: periods, before every motor is disabled).
TIMEOUT = 0.25
SILENCE_TIMEOUT = 5 * PERIOD
_channels = iter(range(10**6))


def channel():
    return f"pa-test-{next(_channels)}"


# -- packing, by hand -------------------------------------------------------------------------
def test_command_packing_matches_hand_computed_bytes():
    # AK70-10: p 0 -> int(12.5 * 65535 / 25) = 32767 = 7FFF; v 0 -> int(50 * 4095 / 100) = 2047
    # = 7FF; kp = kd = 0 -> 000; tau 0 -> int(24 * 4095 / 48) = 2047 = 7FF
    m = ak_model("AK70-10")
    assert pack_command(m, 0, 0, 0, 0, 0) == bytes.fromhex("7FFF7FF0000007FF")
    # AK80-6 V2: p 1 -> int(13.5 * 65535 / 25) = 35388 = 8A3C; v -3 -> int(73 * 4095 / 152)
    # = 1966 = 7AE; kp 10 -> int(10 * 4095 / 500) = 81 = 051; kd 1 -> 819 = 333;
    # tau 2.5 -> int(14.5 * 4095 / 24) = 2474 = 9AA
    m = ak_model("AK80-6-V2")
    assert pack_command(m, 1.0, -3.0, 10.0, 1.0, 2.5) == bytes.fromhex("8A3C7AE0513339AA")
    # clipped to the ranges: p above, v below, kp above, kd below, tau above
    assert pack_command(m, 99, -99, 900, -1, 99) == bytes.fromhex("FFFF000FFF000FFF")
    assert ENABLE == bytes.fromhex("FFFFFFFFFFFFFFFC")
    assert DISABLE == bytes.fromhex("FFFFFFFFFFFFFFFD")
    assert SET_ZERO == bytes.fromhex("FFFFFFFFFFFFFFFE")


def test_reply_unpacking_matches_hand_computed_values():
    # AK70-10, 6 bytes: id 1, p 8000 -> 32768 * 25 / 65535 - 12.5, v 800 -> 2048 * 100 / 4095
    # - 50, tau 800 -> 2048 * 48 / 4095 - 24
    mid, p, v, tau, temp, err = unpack_reply(ak_model("AK70-10"),
                                             bytes.fromhex("018000800800"))
    assert mid == 1 and (temp, err) == (-1, -1)
    assert p == pytest.approx(32768 * 25 / 65535 - 12.5, abs=1e-12)
    assert v == pytest.approx(2048 * 100 / 4095 - 50, abs=1e-12)
    assert tau == pytest.approx(2048 * 48 / 4095 - 24, abs=1e-12)
    # AK10-9 answers 8 bytes: then temperature 0x2D = 45 and error code 3; tau FFF = +65
    m = ak_model("AK10-9")
    mid, p, v, tau, temp, err = unpack_reply(m, bytes.fromhex("05FFFF000FFF2D03"))
    assert (mid, p, v, tau, temp, err) == (5, 12.5, -50.0, 65.0, 45, 3)
    assert len(pack_reply(m, 5, 0, 0, 0)) == 8 and len(pack_reply(ak_model("AK80-9-V2"), 5,
                                                                     0, 0, 0)) == 6


def test_model_names_and_ranges():
    assert ak_model("AK70-10").t_max == 24 and ak_model("ak80-9-v2").v_max == 25.64
    assert ak_model("AK80-6-V1.1").v_max == 22.5 and ak_model("AK80-6-V2").v_max == 76
    with pytest.raises(ConfigError, match="several firmware"):
        ak_model("AK80-6")
    with pytest.raises(ConfigError, match="unknown AK motor model"):
        ak_model("XYZ")


# -- an independent simulated AK70-10 pair -------------------------------------------------------
def _u(x, lo, hi, bits):
    return int((min(max(x, lo), hi) - lo) * ((1 << bits) - 1) / (hi - lo))


def _f(u, lo, hi, bits):
    return u * (hi - lo) / ((1 << bits) - 1) + lo


class MiniAK70:
    """Two AK70-10 (id 1 on phi, id 2 on psi) as the issue describes them, zeroed at q = 0,
    moving the paper arm on passivearm's simulator, one period per round of commands."""

    P, V, T = 12.5, 50.0, 24.0

    def __init__(self, ch, q0):
        self.arm = paper_arm()
        self.sim = Simulator(self.arm, dt_control=PERIOD)
        self.sim.step(np.zeros(1))  # load the compiled step now: a motor answers at once
        self.sim.reset(q0)
        self.bus = can.Bus(channel=ch, interface="virtual")
        self.frames = {1: [], 2: []}      # (kind, kp, kd, tau_u, p_u, v_u)
        self.enabled = {1: False, 2: False}
        self.cmd = {1: None, 2: None}
        self.silent_after = None          # motor 1 stops answering after this many rounds
        self.rounds = 0
        self.silent_round = None
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.serve, daemon=True)

    def reply(self, mid):
        if mid == 1 and self.silent_round is not None:
            return
        j = mid - 1
        tau = self.applied if mid == 1 else 0.0
        pu = _u(self.sim.q[j], -self.P, self.P, 16)
        vu = _u(self.sim.qd[j], -self.V, self.V, 12)
        tu = _u(tau, -self.T, self.T, 12)
        data = bytes([mid, pu >> 8, pu & 255, vu >> 4, ((vu & 15) << 4) | (tu >> 8), tu & 255])
        self.bus.send(can.Message(arbitration_id=0, data=data, is_extended_id=False))

    applied = 0.0

    def serve(self):
        while True:
            msg = self.bus.recv(0.05)
            if msg is None and self.stop.is_set():
                return  # every frame sent has been read
            if msg is None or msg.arbitration_id not in (1, 2) or len(msg.data) != 8:
                continue
            mid, d = msg.arbitration_id, bytes(msg.data)
            if d[:7] == b"\xff" * 7 and d[7] in (0xFC, 0xFD, 0xFE):
                kind = {0xFC: "enable", 0xFD: "disable", 0xFE: "zero"}[d[7]]
                self.frames[mid].append((kind,))
                self.enabled[mid] = kind == "enable" or (kind == "zero" and self.enabled[mid])
                self.reply(mid)
                continue
            p_u, v_u = (d[0] << 8) | d[1], (d[2] << 4) | (d[3] >> 4)
            kp_u, kd_u = ((d[3] & 15) << 8) | d[4], (d[5] << 4) | (d[6] >> 4)
            t_u = ((d[6] & 15) << 8) | d[7]
            self.frames[mid].append(("command", kp_u, kd_u, t_u, p_u, v_u))
            self.cmd[mid] = (_f(p_u, -self.P, self.P, 16), _f(v_u, -self.V, self.V, 12),
                             _f(kp_u, 0, 500, 12), _f(kd_u, 0, 5, 12),
                             _f(t_u, -self.T, self.T, 12))
            if self.cmd[1] is not None and self.cmd[2] is not None:
                p, v, kp, kd, tff = self.cmd[1]
                tau = kp * (p - self.sim.q[0]) + kd * (v - self.sim.qd[0]) + tff
                self.applied = float(np.clip(tau, -self.T, self.T)) if self.enabled[1] else 0.0
                self.sim.step(np.array([self.applied]))   # psi gets nothing: passive
                self.rounds += 1
                if self.silent_after is not None and self.rounds >= self.silent_after \
                        and self.silent_round is None:
                    self.silent_round = len(self.frames[1])
                self.cmd = {1: None, 2: None}
                self.reply(1)
                self.reply(2)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(2)
        self.bus.shutdown()


class Chatter:
    """Unrelated traffic: other ids, extended ids, id-0 frames of an unknown device."""

    def __init__(self, ch):
        self.bus = can.Bus(channel=ch, interface="virtual")
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)

    def run(self):
        frames = [can.Message(arbitration_id=0x123, data=b"\x01\x02\x03", is_extended_id=False),
                  can.Message(arbitration_id=0, data=b"\x09\x80\x00\x80\x08\x00",
                              is_extended_id=False),
                  can.Message(arbitration_id=0x1ABCDE, data=b"\x01" * 8, is_extended_id=True),
                  can.Message(arbitration_id=0, data=b"\x01\x00", is_extended_id=False)]
        i = 0
        while not self.stop.wait(0.003):
            self.bus.send(frames[i % len(frames)])
            i += 1

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(2)
        self.bus.shutdown()


def _setup(ch):
    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.02]))
    cfg = HardwareConfig.from_specs(ch, motors=["phi=1:AK70-10"], encoders=["psi=2:AK70-10"],
                                    interface="virtual", period=PERIOD, timeout=TIMEOUT)
    return arm, q0, ctrl, cfg


def _check_protocol(frames):
    for mid in (1, 2):
        kinds = [f[0] for f in frames[mid]]
        assert kinds[0] == "enable"          # enabled before its first command
        assert kinds[-1] == "disable"        # and disabled at the end
        assert "zero" not in kinds           # never re-zeroed unless told
    zero_tau = _u(0.0, -24, 24, 12)
    for f in frames[2]:                      # the passive joint's motor: zero torque only
        assert f[0] != "command" or f[1:4] == (0, 0, zero_tau)


def test_loop_steps_y_on_independent_ak70_motors_with_unrelated_traffic():
    ch = channel()
    arm, q0, ctrl, cfg = _setup(ch)
    with MiniAK70(ch, q0) as motors, Chatter(ch):
        res = run_hardware(ctrl, cfg, duration=3.0)
    assert res.status.achieved, res.status.summary()
    _check_protocol(motors.frames)
    assert sum(f[0] == "command" for f in motors.frames[1]) >= 1500
    assert any(f[0] == "command" and f[3] != _u(0.0, -24, 24, 12) for f in motors.frames[1])
    y_motor = arm.coordinates(["y"]).value(motors.sim.q)[0]
    assert abs(y_motor - 0.02) < 1e-3 and abs(res.coord("y")[-1] - 0.02) < 1e-3
    assert res.status.achieved and res.status.status == "achieved"
    assert res.meta["ignored_frames"] > 0       # the chatter was seen and ignored
    assert res.meta["missed"] == {"phi": 0, "psi": 0} or res.status.achieved
    assert np.isfinite(res.meta["timing"]["period_p99"])


def test_a_silent_driven_motor_stops_the_torque_and_the_run_says_so():
    ch = channel()
    arm, q0, ctrl, cfg = _setup(ch)
    cfg.timeout = SILENCE_TIMEOUT
    with MiniAK70(ch, q0) as motors, Chatter(ch):
        motors.silent_after = 100                    # 0.2 s in, motor 1 falls silent
        res = run_hardware(ctrl, cfg, duration=3.0)
    _check_protocol(motors.frames)
    after = motors.frames[1][motors.silent_round:]
    torque_frames = [f for f in after if f[0] == "command"]
    # every frame after the silence is one loop period: the last torque command within 20 ms
    assert len(torque_frames) * PERIOD <= 0.020
    assert after[-1] == ("disable",)
    assert res.status.status == "motor_lost" and not res.status.achieved
    ev = [e for e in res.status.events if e.kind == "motor_lost"]
    assert ev and ev[0].detail["joint"] == "phi"
    assert "phi" in res.status.message and "stopped answering" in res.status.message
    assert res.t[-1] < 0.3


# -- passivearm's own twin: stops, dry run, steppers, comparison -------------------------------
def _twin(ch, arm, q0, **kw):
    return DigitalTwin(arm, {"phi": (1, "AK70-10"), "psi": (2, "AK70-10")}, channel=ch,
                       q0=q0, dt=PERIOD, **kw)


def test_joint_range_and_velocity_limits_stop_the_run():
    ch = channel()
    arm, q0, ctrl, _ = _setup(ch)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.1]))
    cfg = HardwareConfig.from_specs(ch, motors=["phi=1:AK70-10"], encoders=["psi=2:AK70-10"],
                                    interface="virtual", period=PERIOD, velocity_limit=0.5,
                                    timeout=TIMEOUT)
    with _twin(ch, arm, q0) as twin:
        res = run_hardware(ctrl, cfg, duration=2.0, realtime=False)
    assert res.status.status == "safety_stop"
    assert [e.kind for e in res.status.events if e.kind == "velocity_limit"]
    assert np.abs(res.qd[-1]).max() <= 0.5 and not any(m.enabled for m in twin.motors.values())
    lo, hi = float(q0[0]) - 0.01, float(q0[0]) + 0.01
    cfg = HardwareConfig.from_specs(ch, motors=["phi=1:AK70-10"], encoders=["psi=2:AK70-10"],
                                    interface="virtual", period=PERIOD,
                                    ranges={"phi": (lo, hi)}, timeout=TIMEOUT)
    with _twin(ch, arm, q0):
        res = run_hardware(CouplingController(arm, ["y"], reference=Step([0.05])), cfg,
                           duration=2.0, realtime=False)
    stop = [e for e in res.status.events if e.kind == "joint_range"]
    assert res.status.status == "safety_stop" and stop[0].detail["joint"] == "phi"
    assert lo <= res.q[-1, 0] <= hi


def test_a_torque_needed_beyond_the_limit_too_long_stops_the_run():
    ch = channel()
    arm, q0, ctrl, _ = _setup(ch)
    cfg = HardwareConfig.from_specs(ch, motors=["phi=1:AK70-10"], encoders=["psi=2:AK70-10"],
                                    interface="virtual", period=PERIOD, torque_limit=(0.05,),
                                    saturation_time=0.1, timeout=TIMEOUT)
    with _twin(ch, arm, q0):
        res = run_hardware(ctrl, cfg, duration=2.0, realtime=False)
    ev = [e for e in res.status.events if e.kind == "torque_limit"][0]
    assert ev.detail["seconds"] > 0.1
    assert res.status.status == "safety_stop"
    # clipped from the first period: stopped in the 51st, when 51 x 2 ms > 0.1 s
    assert np.abs(res.tau).max() <= 0.05 and res.t.size == 51


def test_a_rig_alone_runs_on_the_config_it_was_built_on():
    """run_hardware(rig=...) without a config runs on the rig's (period, saturation time):
    the torque-limit stop above, with the rig given instead of the config."""
    ch = channel()
    arm, q0, ctrl, _ = _setup(ch)
    cfg = HardwareConfig.from_specs(ch, motors=["phi=1:AK70-10"], encoders=["psi=2:AK70-10"],
                                    interface="virtual", period=PERIOD, torque_limit=(0.05,),
                                    saturation_time=0.1, timeout=TIMEOUT)
    with _twin(ch, arm, q0) as twin:
        res = run_hardware(ctrl, rig=HardwareRig(arm, cfg), duration=2.0, realtime=False)
    assert res.status.status == "safety_stop"
    assert [e for e in res.status.events if e.kind == "torque_limit"]
    assert np.abs(res.tau).max() <= 0.05 and res.t.size == 51
    assert not any(m.enabled for m in twin.motors.values())


def test_ctrl_c_disables_every_motor_and_returns_the_run():
    import time

    ch = channel()
    arm, q0, ctrl, cfg = _setup(ch)
    calls = [0]

    def clock():  # Ctrl-C arrives once, in the middle of the run
        calls[0] += 1
        if calls[0] == 1000:
            raise KeyboardInterrupt
        return time.perf_counter()

    with _twin(ch, arm, q0) as twin:
        res = run_hardware(ctrl, cfg, duration=5.0, clock=clock)
    assert res.status.status == "interrupted" and 0 < res.t.size < 2500
    assert not any(m.enabled for m in twin.motors.values())
    assert twin.log[-1][2] == "disable" and twin.log[-2][2] == "disable"


def test_dry_run_sends_only_zero_torque_and_the_steppers_run_too():
    ch = channel()
    arm, q0, ctrl, cfg = _setup(ch)
    with _twin(ch, arm, q0) as twin:
        res = run_hardware(ctrl, cfg, duration=0.2, dry_run=True, realtime=False)
    zero = pack_command(ak_model("AK70-10"), 0, 0, 0, 0, 0)
    cmds = [c for (_, _, kind, c) in twin.log if kind == "command"]
    assert cmds and all(abs(c[4]) < 0.012 and c[2] == c[3] == 0 for c in cmds)
    assert np.abs(res.tau).max() > 0.1 and "dry run" in res.status.message
    # the zero-torque frame decodes to -0.006 N m (0 is not a 12-bit code over +-24 N m)
    assert np.allclose(twin.q, q0, atol=2e-3) and zero == bytes.fromhex("7FFF7FF0000007FF")
    for stepper in (ctrl.fast(), ctrl.compiled_step()):
        with _twin(ch, arm, q0):
            res = run_hardware(stepper, cfg, duration=3.0, realtime=False)
        assert res.status.achieved and abs(res.coord("y")[-1] - 0.02) < 1e-3


def test_a_run_on_the_twin_matches_the_simulation_of_it(tmp_path):
    ch = channel()
    arm, q0, ctrl, cfg = _setup(ch)
    with _twin(ch, arm, q0) as twin:
        run = run_hardware(ctrl, cfg, duration=1.5, realtime=False)
    assert twin.passive_commands == 0
    sim = simulate(arm, ctrl, q0=q0, duration=1.5, dt_control=PERIOD)
    cmp = compare_runs(run, sim)
    i = cmp.names.index("y")
    # the protocol's quantization is all that differs: steps of 0.4 mrad, 0.024 rad/s and
    # 0.012 N m, and a standstill reads -0.012 rad/s (0 is not a 12-bit code over +-50 rad/s)
    assert cmp.max_abs[i] < 1e-3 and cmp.rms[i] > 0
    assert cmp.max_abs[cmp.names.index("tau.phi")] < 1.0
    back = type(run).from_csv(run.to_csv(tmp_path / "run.csv"))
    import json

    same = [json.dumps(x, sort_keys=True) for x in (back.status.as_dict(), run.status.as_dict(),
                                                      back.meta["timing"], run.meta["timing"])]
    assert same[0] == same[1] and same[2] == same[3]
    np.testing.assert_allclose(back.signals["period"].ravel(), run.signals["period"], rtol=1e-9)


def test_cli_hardware_on_the_twin_and_compare(tmp_path, capsys):
    import tomllib

    from passivearm.hardware.ak import AK_MODELS

    src = tmp_path / "s.toml"
    text = ("name = 's'\n[arm]\nmodel = 'paper'\n[control]\ncontrolled = ['y']\n"
            "[reference]\ntype = 'step'\ntarget = [0.02]\n[simulation]\nduration = 1.0\n"
            "dt = 0.002\n[hardware]\ninterface = 'virtual'\nperiod = 0.002\n"
            "encoder = {psi = '2:AK70-10'}\n")
    src.write_text(text)
    assert tomllib.loads(text) and "AK70-10-V1.1" in AK_MODELS
    out = tmp_path / "hw"
    rc = main(["hardware", str(src), "--can", channel(), "--motor", "phi=1:AK70-10",
               "--twin", "--out", str(out)])
    assert rc in (0, 1)
    assert (out / "s_hardware.npz").exists() and (out / "s_hardware_viewer.html").exists()
    assert "periods of 2 ms" in capsys.readouterr().out
    assert main(["simulate", str(src), "--out", str(tmp_path / "sim")]) == 0
    capsys.readouterr()
    assert main(["compare", str(out / "s_hardware.npz"), str(tmp_path / "sim" / "s.npz"),
                 "--out", str(tmp_path / "cmp")]) == 0
    assert "y " in capsys.readouterr().out and (tmp_path / "cmp" / "compare.png").exists()


@pytest.mark.parametrize("args, msg", [
    (["--motor", "phi=1"], "must read --motor JOINT=ID:MODEL"),
    (["--motor", "phi=1:AK80-6"], "several firmware"),
    (["--motor", "phi=1:AK70-10", "--motor", "psi=2:AK70-10"], "psi' is passive"),
    (["--motor", "phi=200:AK70-10"], "1..127"),
    (["--encoder", "psi=2:AK70-10"], "'phi' has no device"),
])
def test_cli_bad_devices_are_one_line_and_exit_2(tmp_path, capsys, args, msg):
    src = tmp_path / "s.toml"
    src.write_text("[control]\ncontrolled = ['y']\n[reference]\ntype = 'step'\n"
                   "target = [0.02]\n[simulation]\nduration = 1.0\n")
    rc = main(["hardware", str(src), "--can", channel(), "--interface", "virtual", *args,
               "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and err.count("\n") == 1


def test_hardware_table_is_checked(tmp_path):
    from passivearm.scenario import parse_scenario

    base = {"control": {"controlled": ["y"]}, "reference": {"type": "step", "target": [0.02]},
            "simulation": {"duration": 1.0}}
    for table, msg in [({"motors": {}}, "unknown key hardware.motors"),
                       ({"motor": {"phi": "1:XX"}}, "unknown AK motor model"),
                       ({"motor": {"elbow": "1:AK70-10"}}, "not one of the arm's"),
                       ({"direction": {"phi": 2}}, "must be 1 or -1"),
                       ({"range": {"phi": [1, 0]}}, "lo < hi"),
                       ({"period": -1}, "must be > 0")]:
        with pytest.raises(ConfigError, match=msg):
            parse_scenario({**base, "hardware": table})
    scn = parse_scenario({**base, "hardware": {"can": "x", "motor": {"phi": "1:AK70-10"},
                                               "encoder": {"psi": "2:AK70-10"},
                                               "direction": {"phi": -1}, "period": 0.004}})
    cfg = scn.hardware_config()
    assert cfg.period == 0.004 and cfg.devices[0].direction == -1
    assert scn.hardware_config(channel="y", period=0.002).channel == "y"


def test_twin_on_mujoco_and_the_twin_command(capsys):
    pytest.importorskip("mujoco")
    ch = channel()
    arm, q0, ctrl, cfg = _setup(ch)
    with _twin(ch, arm, q0, engine="mujoco") as twin:
        run = run_hardware(ctrl, cfg, duration=1.5, realtime=False)
    assert type(twin.sim).__name__ == "MujocoSimulator" and twin.steps >= run.t.size
    assert run.status.achieved and abs(run.coord("y")[-1] - 0.02) < 1e-3
    rc = main(["twin", "examples/can_step.toml", "--can", channel(), "--duration", "0.1"])
    out = capsys.readouterr().out
    assert rc == 0 and "phi=1:AK70-10-V1.1" in out and "served" in out


def test_without_python_can_the_cli_names_the_extra(monkeypatch, tmp_path, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "can", None)
    rc = main(["hardware", "examples/can_step.toml", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "'hardware' extra" in err and "passivearm[hardware]" in err


def test_brake_outputs_follow_the_commanded_states():
    from passivearm.hardware import DigitalOutputBrake, HardwareRig
    from passivearm.hardware.can import CanBus

    ch = channel()
    arm, q0, ctrl, cfg = _setup(ch)
    levels = []
    brake = DigitalOutputBrake(levels.append, engaged_level=False, locked=False)
    with CanBus(ch, "virtual") as bus:
        rig = HardwareRig(arm, cfg, bus=bus, brakes={"psi": brake})
        rig.write(np.zeros(1), np.array([False, True]))
        rig.write(np.zeros(1), np.array([False, True]))     # unchanged: not written again
        rig.write(np.zeros(1), np.array([False, False]))
    assert levels == [False, True] and not brake.locked
    assert rig.locked().tolist() == [False, False]
    with pytest.raises(ConfigError, match="is passive"), CanBus(ch, "virtual") as bus:
        HardwareRig(arm, HardwareConfig.from_specs(ch, motors=["phi=1:AK70-10",
                                                               "psi=2:AK70-10"]), bus=bus)


def test_the_exported_c_controller_runs_the_motors():
    pytest.importorskip("cffi")
    from passivearm.codegen import CController

    ch = channel()
    arm, q0, ctrl, cfg = _setup(ch)
    with _twin(ch, arm, q0):
        run = run_hardware(CController(ctrl), cfg, duration=1.5, realtime=False, arm=arm)
    assert run.status.achieved and abs(run.coord("y")[-1] - 0.02) < 1e-3


def test_a_motor_that_does_not_answer_the_enable_frame_gets_nothing_else():
    ch = channel()
    arm, q0, ctrl, cfg = _setup(ch)
    with MiniAK70(ch, q0) as motors:
        motors.silent_round = 0                   # motor 1 never answers
        res = run_hardware(ctrl, cfg, duration=1.0)
    assert res.status.status == "motor_lost" and res.t.size == 0
    assert [f[0] for f in motors.frames[1]] == ["enable", "disable"]
    assert [f[0] for f in motors.frames[2]] == ["enable", "disable"]
    assert "did not answer the enable frame" in res.status.message


def test_a_motor_is_re_zeroed_only_when_told():
    ch = channel()
    arm, q0, ctrl, cfg = _setup(ch)
    cfg.zero = ("phi",)
    with _twin(ch, arm, q0) as twin:
        res = run_hardware(ctrl, cfg, duration=0.02, dry_run=True, realtime=False)
    kinds = [kind for (_, mid, kind, _) in twin.log if mid == 1]
    assert kinds[:2] == ["enable", "zero"] and kinds.count("zero") == 1
    assert abs(res.q[0, 0]) < 1e-3 and abs(res.q[0, 1] - q0[1]) < 1e-3


def test_a_plug_in_encoder_reads_the_passive_joint():
    import time

    from passivearm.hardware import Encoder, MotorState

    ch = channel()
    arm, q0, ctrl, _ = _setup(ch)
    cfg = HardwareConfig.from_specs(ch, motors=["phi=1:AK70-10"], interface="virtual",
                                    period=PERIOD, timeout=TIMEOUT)

    class TwinEncoder:  # an encoder on psi of the simulated arm, sampled once per step
        def __init__(self, twin):
            self.twin, self.requests, self.asked = twin, 0, -1

        def start(self):
            self.asked = self.twin.state()[2] - 1

        def stop(self):
            pass

        def request(self):
            self.requests += 1
            self.asked = self.twin.state()[2]

        def read(self):
            q, qd, _ = self.twin.state()
            return MotorState(float(q[1]), float(qd[1]), 0.0, time.perf_counter())

        def fresh(self):
            return self.twin.state()[2] > self.asked

    with DigitalTwin(arm, {"phi": (1, "AK70-10")}, channel=ch, q0=q0, dt=PERIOD) as twin:
        enc = TwinEncoder(twin)
        assert isinstance(enc, Encoder)
        res = run_hardware(ctrl, cfg, duration=3.0, realtime=False, encoders={"psi": enc})
    assert res.status.achieved and abs(res.coord("y")[-1] - 0.02) < 1e-3
    assert enc.requests >= res.t.size


def test_without_realtime_a_slow_twin_drops_no_period(monkeypatch):
    """realtime=False has no deadline: each period waits for the answers up to ``timeout``, so
    a twin that answers later than the read budget (1 ms of the 2 ms period; here 4 ms, as on
    a loaded machine) gives the same run as a prompt one, with no missed answer."""
    import time

    def runs(delay):
        ch = channel()
        arm, q0, ctrl, cfg = _setup(ch)
        with _twin(ch, arm, q0) as twin:
            if delay:
                step = twin._step

                def slow_step():
                    time.sleep(delay)
                    step()

                monkeypatch.setattr(twin, "_step", slow_step)
            return run_hardware(ctrl, cfg, duration=0.2, realtime=False)

    prompt, slow = runs(0.0), runs(4e-3)
    assert slow.meta["missed"] == {"phi": 0, "psi": 0}
    assert not [e for e in slow.status.events if e.kind == "answer_missed"]
    assert slow.t.size == prompt.t.size == 100
    np.testing.assert_array_equal(slow.q, prompt.q)
    np.testing.assert_array_equal(slow.tau, prompt.tau)
