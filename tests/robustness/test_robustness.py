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
from passivearm.robustness import SweepSpec, run_chunk, run_sweep
from passivearm.robustness.chunks import (
    Actuator,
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
def test_sweep_equals_serial_compiled_rollouts(tmp_path):
    from passivearm.analysis.batch import rollout_batch

    spec = SweepSpec.build(["coupling_y"], ["initial_offset"], samples=5, chunk_size=2,
                           sizes={"initial_offset": [0.02, 0.3]}, workspace=0)
    res = run_sweep(spec, out=tmp_path, workers=0, progress=False, report=False)
    arm = model_arm()
    c = CONTROLLERS["coupling_y"]
    for pert, size in (("nominal", 0.0), ("initial_offset", 0.02), ("initial_offset", 0.3)):
        cell = ChunkSpec("coupling_y", pert, size, 0, 5, 0).cell
        Q = []
        for k in range(5):
            rt, re, _ = rollout_rngs(0, cell, k)
            q0 = start_posture(arm, c, rt, k)
            if pert != "nominal":
                q0 = q0 + np.asarray(PERTURBATIONS[pert].effects(size, re, 2).q_offset)
            Q.append(q0)
        b = rollout_batch(arm, ["y"], np.array(Q), target=[0.05], duration=c.duration,
                          band=1e-4, parallel=False)
        rows = [r for r in res.rows if r["perturbation"] == pert and r["size"] == size]
        assert [r["sample"] for r in rows] == list(range(5))
        assert all(r["compiled"] for r in rows)
        np.testing.assert_array_equal([r["error"] for r in rows], b.final_error)
        np.testing.assert_array_equal([r["peak_torque"] for r in rows], b.peak_torque)
        np.testing.assert_array_equal([r["time"] for r in rows], b.settling_time)
        ok = (b.status == 0) & (b.final_error <= 1e-4) & (b.peak_torque < 30.0)
        assert [r["success"] for r in rows] == ok.tolist()
    # the large offset breaks some rollouts (the criteria can fail), the nominal passes
    assert all(r["success"] for r in res.rows if r["perturbation"] == "nominal")
    assert not all(r["success"] for r in res.rows if r["size"] == 0.3)


def test_readable_simulator_equals_compiled_path():
    spec = ChunkSpec("coupling_x", "initial_offset", 0.05, 0, 3, 7)
    a, b = run_chunk(spec), run_chunk(spec, readable=True)
    assert a["compiled"].all() and not b["compiled"].any()
    np.testing.assert_allclose(a["error"], b["error"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["peak_torque"], b["peak_torque"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a["time"], b["time"])
    np.testing.assert_array_equal(a["success"], b["success"])


# -- the effects act as stated ------------------------------------------------------------
class _Probe:
    """A controller whose torque is the sample index (one motor), which locks the brake of
    joint 2 at t = 0.010 s; records what the simulator applied."""

    def __init__(self, arm):
        self.arm, self.controlled, self.reference = arm, (), None

    def reset(self):
        return None

    def brake_command(self, t, q, qd, memory, locked):
        return np.array([False, t >= 0.010 - 1e-12])

    def compute(self, t, q, qd, memory, locked=None, saturated=False):
        return np.array([round(t * 1e3) * 0.01]), memory, math.nan


def test_actuator_delay_lag_noise_and_brake_delay():
    from passivearm.sim import simulate

    arm = model_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    rng = np.random.default_rng(0)
    base = simulate(arm, Actuator(_Probe(arm), Effects(), rng, 1e-3), q0=q0, duration=0.05)
    u = base.tau[:, 0]
    np.testing.assert_allclose(u, np.arange(u.size) * 0.01)
    d = simulate(arm, Actuator(_Probe(arm), Effects(delay=3), rng, 1e-3), q0=q0,
                 duration=0.05).tau[:, 0]
    np.testing.assert_array_equal(d[:3], 0.0)
    np.testing.assert_allclose(d[3:], u[:-3])  # shifted by exactly 3 samples
    T = 0.01
    lag = simulate(arm, Actuator(_Probe(arm), Effects(torque_lag=T), rng, 1e-3), q0=q0,
                   duration=0.05).tau[:, 0]
    a = 1 - math.exp(-1e-3 / T)
    s, want = 0.0, []
    for v in u:
        s += a * (v - s)
        want.append(s)
    np.testing.assert_allclose(lag, want, rtol=1e-13)
    noisy = simulate(arm, Actuator(_Probe(arm), Effects(torque_noise=0.5),
                                   np.random.default_rng(1), 1e-3), q0=q0, duration=2.0)
    e = noisy.tau[:, 0] - np.arange(noisy.tau.shape[0]) * 0.01
    e = e[np.abs(noisy.tau[:, 0]) < 30.0]
    assert abs(np.std(e) - 0.5) < 0.05 and abs(np.mean(e)) < 0.05
    # the brake locks 12 periods after the command (given at 0.010 s): at sample 10 + 12
    lk = simulate(arm, Actuator(_Probe(arm), Effects(brake_delay=12), rng, 1e-3), q0=q0,
                  duration=0.05).locked[:, 1]
    assert np.flatnonzero(lk)[0] == 10 + 12
    lk0 = base.locked[:, 1]
    assert np.flatnonzero(lk0)[0] == 10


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
    s = ChunkSpec("coupling_y", "position_noise", 1e-3, 0, 2, 3)
    x, y = run_chunk(s), run_chunk(s)
    np.testing.assert_array_equal(x["error"], y["error"])
    assert x["error"][0] != x["error"][1]  # different streams per sample
    small = run_chunk(ChunkSpec("coupling_y", "position_noise", 1e-6, 0, 2, 3))
    assert small["success"].all()
    assert np.mean(x["error"]) > 10 * np.mean(small["error"])  # the error grows with noise


# -- store: resume, no half-written chunk ---------------------------------------------------
def _small(**kw):
    return SweepSpec.build(["coupling_y"], ["torque_noise"], samples=2, chunk_size=1,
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

    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "passivearm", "robustness", "--workers", "0", "--controllers",
           "coupling_y", "--perturbations", "torque_noise", "--size",
           "torque_noise=0.05,2.0", "--samples", "2", "--chunk-size", "1", "--workspace", "0",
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
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before it could be killed"
    finally:
        proc.kill()
        proc.wait(timeout=60)
    got = store.keys()
    assert 1 <= len(got) < len(plan_chunks(_small()))
    assert all(store.load(k) is not None for k in got)  # every named chunk is complete
    assert not (out / "results.csv").exists()
    res = run_sweep(_small(), out=out, workers=0, progress=False, report=False)
    assert res.stored == len(got)
    ref = run_sweep(_small(), out=tmp_path / "ref", workers=0, progress=False, report=False)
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
    distributed = pytest.importorskip("distributed")
    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None, silence_logs=40)
    try:
        yield cl
    finally:
        cl.close(timeout=30)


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
    ["--perturbations", "brake_holding"],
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
