"""The robustness benchmark: chunks equal the compiled batched rollouts bit for bit, the
effects act as stated, the store resumes without reading a partial chunk, Dask runs (local
cluster through --scheduler, a killed worker) give the same numbers, bad input exits 2."""

from __future__ import annotations

import math
import os
import signal
import socket

import numpy as np
import pytest

from passivearm.cli import main
from passivearm.errors import DynamicSingularityError, NonFiniteError
from passivearm.robustness import SweepSpec, run_chunk, run_sweep
from passivearm.robustness.chunks import (
    ChunkSpec,
    model_arm,
    perturbed_arm,
    rollout_rngs,
    start_posture,
)
from passivearm.robustness.run import plan_chunks
from passivearm.robustness.spec import CONTROLLERS, PERTURBATIONS, Effects
from passivearm.robustness.store import ChunkStore

FIELDS = ("success", "error", "peak_torque", "status", "time")


def _numbers(res):
    return [(r["controller"], r["perturbation"], r["size"], r["sample"],
             *(r[f] for f in FIELDS)) for r in res.rows]


def _same(a, b):
    """Equal rows, NaN equal to NaN (bit for bit otherwise)."""
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            assert u == v or (isinstance(u, float) and math.isnan(u) and math.isnan(v)), (x, y)


# -- the compiled path equals serial compiled rollouts ------------------------------------
def _serial(controller, pert, size, k, seed=0):
    """Rollout k of a cell as ONE compiled rollout with effects (rollout_effects), from the
    sample's start, plant, effects and noise seed."""
    from passivearm.control import CouplingController, Step
    from passivearm.sim.hw_rollout import rollout_effects

    arm = model_arm()
    c = CONTROLLERS[controller]
    cell = ChunkSpec(controller, pert, size, 0, 1, seed).cell
    rt, re, sim_seed = rollout_rngs(seed, cell, k)
    q0 = start_posture(arm, c, rt, k)
    eff = Effects() if pert == "nominal" else PERTURBATIONS[pert].effects(size, re, arm.n)
    if eff.q_offset:
        q0 = q0 + np.asarray(eff.q_offset)
    try:
        r = rollout_effects(CouplingController(arm, [c.controlled],
                                               reference=Step(list(c.target))),
                            plant=perturbed_arm(arm, eff.model), effects=eff.hardware(1e-3),
                            rng=np.random.default_rng(sim_seed), q0=q0, duration=c.duration,
                            band=1e-4)
    except (DynamicSingularityError, NonFiniteError) as e:  # the run stopped: its metrics
        r = e.result
    return r.meta["metrics"]


def test_sweep_equals_serial_compiled_rollouts(tmp_path):
    sizes = {"initial_offset": [0.3], "torque_noise": [0.5], "model_error.masses": [0.5],
             "computation_delay": [2], "encoder_resolution": [2 * math.pi / 2**12]}
    spec = SweepSpec.build(["coupling_y"], list(sizes), samples=3, chunk_size=2, sizes=sizes,
                           workspace=0)
    res = run_sweep(spec, out=tmp_path, workers=0, progress=False, report=False)
    assert res.computed == 2 * (1 + len(sizes))  # chunks of 2 + 1 rollouts per cell
    for pert, size in [("nominal", 0.0)] + [(p, v[0]) for p, v in sizes.items()]:
        rows = [r for r in res.rows if r["perturbation"] == pert and r["size"] == size]
        assert [r["sample"] for r in rows] == [0, 1, 2]
        assert all(r["compiled"] for r in rows)
        for r in rows:
            m = _serial("coupling_y", pert, size, r["sample"])
            assert r["error"] == m["final_error"] and r["peak_torque"] == m["peak_torque"]
            assert r["time"] == m["settling_time"] or (
                math.isnan(r["time"]) and math.isnan(m["settling_time"]))
            ok = m["status"] == 0 and m["final_error"] <= 1e-4 and m["peak_torque"] < 30.0
            assert r["success"] == ok
    # the nominal passes; the large offset breaks some rollouts (the criteria can fail)
    assert all(r["success"] for r in res.rows if r["perturbation"] == "nominal")
    assert not all(r["success"] for r in res.rows if r["perturbation"] == "initial_offset")
    # another chunking gives the same numbers
    again = run_sweep(spec.with_(chunk_size=3), out=tmp_path / "3", workers=0, progress=False,
                      report=False)
    _same(_numbers(again), _numbers(res))


@pytest.mark.parametrize("controller, pert, size", [
    ("coupling_x", "initial_offset", 0.05),
    ("coupling_y", "torque_noise", 0.5),
    ("coupling_x", "torque_lag", 0.05),
    ("joint_space", "computation_delay", 2),
    ("coupling_y", "encoder_resolution", 2 * math.pi / 2**12),
    ("coupling_y", "position_noise", 1e-3),
    ("coupling_y", "model_error.inertia", -0.5),
])
def test_readable_simulator_equals_compiled_path(controller, pert, size):
    spec = ChunkSpec(controller, pert, size, 0, 2, 7)
    a, b = run_chunk(spec), run_chunk(spec, readable=True)
    assert a["compiled"].all() and not b["compiled"].any()
    np.testing.assert_allclose(a["error"], b["error"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["peak_torque"], b["peak_torque"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a["time"], b["time"])
    np.testing.assert_array_equal(a["success"], b["success"])


# -- the effects act as stated ------------------------------------------------------------
class _Probe:
    """A controller whose torque is the sample index (one motor), which locks the brake of
    joint 2 at t = 0.010 s."""

    def __init__(self, arm):
        self.arm, self.controlled, self.reference = arm, (), None

    def reset(self):
        return None

    def brake_command(self, t, q, qd, memory, locked):
        return np.array([False, t >= 0.010 - 1e-12])

    def compute(self, t, q, qd, memory, locked=None, saturated=False):
        return np.array([round(t * 1e3) * 0.01]), memory, math.nan


def test_perturbations_act_as_stated_through_the_hardware_effects():
    from passivearm.sim import effects as fx
    from passivearm.sim import simulate

    assert Effects().hardware(1e-3) is None
    h = Effects(position_noise=1e-4, resolution=1e-3, torque_noise=0.1, torque_lag=0.01,
                delay=2, brake_delay=5, holding_torque=0.2).hardware(1e-3)
    assert h.sensor == fx.Sensor(noise=1e-4, resolution=1e-3)
    assert h.actuator == fx.Actuator(noise_std=0.1, lag=0.01) and h.delay == 2
    assert h.brake == fx.Brake(engage_delay=5e-3, release_delay=5e-3, holding_torque=0.2)

    arm = model_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)

    def run(eff, seed=0, duration=0.05):
        return simulate(arm, _Probe(arm), q0=q0, duration=duration, effects=eff.hardware(1e-3),
                        rng=np.random.default_rng(seed))

    base = run(Effects())
    u = base.tau[:, 0]
    np.testing.assert_allclose(u, np.arange(u.size) * 0.01)
    d = run(Effects(delay=3)).signals["tau_applied"][:, 0]
    np.testing.assert_array_equal(d[:3], 0.0)
    np.testing.assert_array_equal(d[3:], u[:-3])  # shifted by exactly 3 samples
    noisy = run(Effects(torque_noise=0.5), seed=1, duration=2.0)
    e = noisy.signals["tau_applied"][:, 0] - noisy.tau[:, 0]
    assert abs(np.std(e) - 0.5) < 0.05 and abs(np.mean(e)) < 0.05
    # the brake locks 12 periods after the command (given at 0.010 s): at sample 10 + 12
    assert np.flatnonzero(run(Effects(brake_delay=12)).locked[:, 1])[0] == 10 + 12
    assert np.flatnonzero(base.locked[:, 1])[0] == 10


def test_brake_holding_torque_below_the_load_fails_point_to_point():
    """The nominal task loads the locked brake with up to 0.12 N m: a brake holding 0.5 N m
    changes nothing, one of 0.02 N m slips so far that the executor misses the goal."""
    nominal = run_chunk(ChunkSpec("ptp", "nominal", 0.0, 0, 1, 0))
    strong = run_chunk(ChunkSpec("ptp", "brake_holding", 0.5, 0, 1, 0))
    weak = run_chunk(ChunkSpec("ptp", "brake_holding", 0.02, 0, 1, 0))
    assert nominal["success"][0] and strong["success"][0]
    assert strong["time"][0] == nominal["time"][0]
    assert not weak["success"][0] and weak["error"][0] > 1e-4


def test_perturbed_arm_and_model_error_fail_the_criteria():
    arm = model_arm()
    p = perturbed_arm(arm, (("masses", 0.2), ("viscous", -0.5)))
    np.testing.assert_allclose(p.params[:, 0], arm.params[:, 0] * 1.2)
    np.testing.assert_allclose(p.params[:, 5], arm.params[:, 5] * 0.5)
    np.testing.assert_array_equal(p.params[:, 1], arm.params[:, 1])
    assert p.actuation == arm.actuation
    # a 10 % length error moves the true tip by millimetres: y misses its target
    bad = run_chunk(ChunkSpec("coupling_y", "model_error.lengths", 0.1, 0, 1, 0))
    assert not bad["success"][0] and bad["error"][0] > 1e-3
    # a 20 % mass error is rejected by the closed loop
    ok = run_chunk(ChunkSpec("coupling_y", "model_error.masses", 0.2, 0, 1, 0))
    assert ok["success"][0] and ok["error"][0] < 1e-4


def test_ptp_nominal_reaches_goal_and_position_noise_is_seeded():
    a = run_chunk(ChunkSpec("ptp", "nominal", 0.0, 0, 1, 0))
    assert a["success"][0] and a["error"][0] < 1e-4 and a["status"][0] == 0
    s = ChunkSpec("coupling_y", "position_noise", 1e-3, 0, 32, 3)
    x, y = run_chunk(s), run_chunk(s)
    np.testing.assert_array_equal(x["error"], y["error"])
    assert len(set(x["error"].tolist())) == 32  # different streams per sample
    small = run_chunk(ChunkSpec("coupling_y", "position_noise", 1e-6, 0, 32, 3))
    assert small["success"].all()
    assert np.median(x["error"]) > 5 * np.median(small["error"])  # it grows with the noise


# -- store: resume, no half-written chunk ---------------------------------------------------
def _small(samples=2, **kw):
    return SweepSpec.build(["coupling_y"], ["torque_noise"], samples=samples, chunk_size=1,
                           sizes={"torque_noise": [0.05, 2.0]}, workspace=0, **kw)


def test_interrupted_run_resumes_and_recomputes_nothing(tmp_path):
    ref = run_sweep(_small(), out=tmp_path / "ref", workers=0, progress=False)
    out = tmp_path / "run"

    def stop(done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(_small(), out=out, workers=0, progress=False, on_chunk=stop)
    store = ChunkStore(out)
    assert len(store.keys()) == 2
    assert not (out / "results.csv").exists()
    assert not list((out / "chunks").glob(".*"))  # no temporary file left behind
    for k in store.keys():
        assert store.load(k) is not None
    # a chunk file cut short (a disk error) is never read back: it is recomputed
    victim = sorted(store.keys())[0]
    data = store.path(victim).read_bytes()
    store.path(victim).write_bytes(data[: len(data) // 2])
    assert store.load(victim) is None
    res = run_sweep(_small(), out=out, workers=0, progress=False)
    assert res.computed == len(plan_chunks(_small())) - 1 and res.stored == 1
    _same(_numbers(res), _numbers(ref))
    again = run_sweep(_small(), out=out, workers=0, progress=False)
    assert again.computed == 0
    _same(_numbers(again), _numbers(ref))
    for f in ("results.csv", "summary.json", "report.html"):
        assert (out / f).stat().st_size > 0
    assert "data:image/png;base64" in (out / "report.html").read_text()
    # the strong noise fails, the weak passes: the score is the fraction passed
    assert 0 < res.scores["coupling_y"] < 1


def test_process_killed_mid_run_resumes_with_complete_files(tmp_path):
    import subprocess
    import sys
    import time

    # 61 chunks of a few ms each (warm): the kill lands while most are still to run
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "passivearm", "robustness", "--workers", "0", "--controllers",
           "coupling_y", "--perturbations", "torque_noise", "--size",
           "torque_noise=0.05,2.0", "--samples", "30", "--chunk-size", "1", "--workspace", "0",
           "--no-progress", "--out", str(out)]
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (os.path.dirname(os.path.dirname(
        __import__("passivearm").__file__)), env.get("PYTHONPATH", "")) if p)
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    store = ChunkStore(out)
    try:
        t0 = time.monotonic()
        while len(store.keys()) < 1 and proc.poll() is None and time.monotonic() - t0 < 300:
            time.sleep(0.01)
        assert proc.poll() is None, "the run ended before it could be killed"
    finally:
        proc.kill()
        proc.wait(timeout=60)
    got = store.keys()
    assert 1 <= len(got) < len(plan_chunks(_small(30)))
    assert all(store.load(k) is not None for k in got)  # every named chunk is complete
    assert not (out / "results.csv").exists()
    res = run_sweep(_small(30), out=out, workers=0, progress=False, report=False)
    assert res.stored == len(got)
    ref = run_sweep(_small(30), out=tmp_path / "ref", workers=0, progress=False, report=False)
    _same(_numbers(res), _numbers(ref))


def test_interrupted_write_leaves_no_chunk(tmp_path, monkeypatch):
    store = ChunkStore(tmp_path)
    arrays = run_chunk(ChunkSpec("coupling_y", "nominal", 0.0, 0, 1, 0))

    def broken(f, **kw):
        f.write(b"PK\x03\x04partial")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(OSError):
        store.save("abc", arrays, {})
    assert store.keys() == set() and not list(store.dir.iterdir())


def test_key_depends_on_configuration_and_version():
    a = ChunkSpec("coupling_y", "torque_noise", 0.1, 0, 2, 0)
    assert a.key == ChunkSpec("coupling_y", "torque_noise", 0.1, 0, 2, 0).key
    assert a.key != ChunkSpec("coupling_y", "torque_noise", 0.1, 0, 2, 1).key
    assert a.key != ChunkSpec("coupling_y", "torque_noise", 0.2, 0, 2, 0).key
    assert a.key != ChunkSpec("coupling_y", "torque_noise", 0.1, 0, 2, 0, version="9").key
    assert a.cell == ChunkSpec("coupling_y", "torque_noise", 0.1, 4, 6, 0).cell


# -- Dask ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cluster():
    pytest.importorskip("distributed")
    from passivearm._optional import close_cluster, local_cluster

    client, cl = local_cluster(2, "the robustness tests")
    try:
        yield cl
    finally:
        close_cluster(client, cl)


def test_cli_through_scheduler_equals_serial(cluster, tmp_path, capsys):
    ref = run_sweep(_small(seed=4), out=tmp_path / "ref", workers=0, progress=False,
                    report=False)
    out = tmp_path / "dask"
    rc = main(["robustness", "--scheduler", cluster.scheduler_address, "--controllers",
               "coupling_y", "--perturbations", "torque_noise", "--size",
               "torque_noise=0.05,2.0", "--samples", "2", "--chunk-size", "1", "--seed", "4",
               "--workspace", "0", "--out", str(out), "--no-progress"])
    assert rc == 0
    assert "robustness scores: coupling_y" in capsys.readouterr().out
    res = run_sweep(_small(seed=4), out=out, workers=0, progress=False, report=False)
    assert res.computed == 0  # all read back from the chunks the cluster computed
    _same(_numbers(res), _numbers(ref))


def test_killed_worker_gives_the_same_numbers(cluster, tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = SweepSpec.build(["coupling_y"], ["torque_noise"], samples=3, chunk_size=1,
                           sizes={"torque_noise": [0.05, 0.5]}, workspace=0, seed=2)
    ref = run_sweep(spec, out=tmp_path / "ref", workers=0, progress=False, report=False)
    with distributed.Client(cluster.scheduler_address, timeout=30,
                            set_as_default=False) as c:
        pids = c.run(os.getpid)
    killed = []

    def kill(done, total):
        if not killed:
            os.kill(next(iter(pids.values())), signal.SIGKILL)
            killed.append(done)

    res = run_sweep(spec, out=tmp_path / "dask", scheduler=cluster.scheduler_address,
                    progress=False, report=False, on_chunk=kill, stall_timeout=300)
    assert killed and res.computed == len(plan_chunks(spec))
    _same(_numbers(res), _numbers(ref))


# -- bad input -------------------------------------------------------------------------------
def _free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.mark.parametrize("args", [
    ["--controllers", "lqr"],
    ["--perturbations", "wind"],
    ["--size", "torque_noise="],
    ["--size", "computation_delay=1.5"],
    ["--size", "brake_holding=-0.1"],
    ["--samples", "0"],
    ["--scheduler", "127.0.0.1:8786"],
    "unreachable",
])
def test_bad_input_one_line_exit_2_nothing_written(args, tmp_path, capsys):
    if args == "unreachable":
        args = ["--scheduler", f"tcp://127.0.0.1:{_free_port()}", "--connect-timeout", "1"]
    out = tmp_path / "out"
    rc = main(["robustness", *args, "--quick", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("passivearm: error:") and "\n" not in err
    assert not out.exists()
