"""Run files carry the arm; the drawing follows the arm's kinematics; animations decode with
the frame count and duration the speed and frame rate imply; bad input is refused cleanly."""

import json
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from passivearm import SimResult, paper_arm
from passivearm.errors import ConfigError, ModelError
from passivearm.model.describe import arm_from_spec
from passivearm.report.animate import frame_times, gif_fps
from passivearm.viewer import RunDrawing

iio = pytest.importorskip("imageio.v2", reason="pip install 'passivearm[viz]'")


def test_npz_round_trip_keeps_the_arm_and_old_files_still_load(planar_run, tmp_path):
    p = planar_run.to_npz(tmp_path / "run.npz")
    back = SimResult.load(p)
    assert back.arm_spec == json.loads(json.dumps(planar_run.arm_spec))
    arm = arm_from_spec(back.arm_spec)
    ref = paper_arm()
    np.testing.assert_array_equal(arm.params, ref.params)
    assert arm.actuation == ref.actuation and arm.joint_names == ref.joint_names
    # the CSV carries it too
    assert SimResult.load(planar_run.to_csv(tmp_path / "run.csv")).arm_spec == back.arm_spec
    # a file written before arm_spec existed: same arrays, no key
    with np.load(p) as d:
        old = {k: d[k] for k in d.files if k != "arm_spec"}
    np.savez(tmp_path / "old.npz", **old)
    legacy = SimResult.load(tmp_path / "old.npz")
    assert legacy.arm_spec is None
    with pytest.raises(ModelError, match="--arm paper"):
        RunDrawing.from_result(legacy)
    d = RunDrawing.from_result(legacy, "paper")
    assert d.kind == "planar"


def test_planar_drawing_is_the_arms_kinematics_and_shows_the_brake(planar_run):
    d = RunDrawing.from_result(planar_run)
    arm = paper_arm()
    k = len(d.t) // 2
    np.testing.assert_allclose(d.points[k, 1:], arm.joint_positions(planar_run.q[d.index[k]]),
                               atol=1e-15)
    # the drawn tip is the logged tip (x, y) of every sample
    np.testing.assert_allclose(d.tip, planar_run.p[d.index], atol=1e-12)
    assert list(d.passive) == [False, True] and list(d.brakes) == [False, True]
    i_lock = np.searchsorted(d.t, 0.35)
    assert not d.locked[: i_lock - 1, 1].any() and d.locked[i_lock + 1:, 1].all()
    # the target of a controlled y is a line y = y_ref(t): x free, y the reference
    assert np.isnan(d.target[:, 0]).all()
    np.testing.assert_allclose(d.target[:, 1], planar_run.ref[d.index, 0])


def test_spatial_drawing_puts_the_hand_where_mujoco_logged_it(spatial_run):
    d = RunDrawing.from_result(spatial_run)
    assert d.kind == "spatial" and d.dim == 3 and d.tracked_name == "hand"
    logged = np.column_stack([spatial_run.coord(c) for c in ("hand.x", "hand.y", "hand.z")])
    np.testing.assert_allclose(d.tracked, logged[d.index], atol=1e-12)
    # the hand body is the origin of its joint j5 (the passive one, points[0] is the base)
    np.testing.assert_allclose(d.points[:, 5], d.tracked, atol=1e-12)
    assert list(np.flatnonzero(d.passive)) == [4] and not d.brakes.any()
    # joint axes are unit vectors; the hand (j5 -> j6, 0.15 m in the file) keeps its length
    # while it swings
    np.testing.assert_allclose(np.linalg.norm(d.axes, axis=2), 1.0, atol=1e-12)
    link = d.points[:, 6] - d.points[:, 5]
    np.testing.assert_allclose(np.linalg.norm(link, axis=1), 0.15, atol=1e-12)
    assert np.ptp(link, axis=0).max() > 1e-3


@pytest.mark.parametrize("fps,speed", [(20, 1.0), (25, 0.25), (30, 2.0)])
def test_gif_frame_count_and_duration(planar_run, tmp_path, fps, speed):
    from PIL import Image

    out = planar_run.animate(tmp_path / "arm.gif", fps=fps, speed=speed, size=(320, 240),
                             dpi=50)
    rate = gif_fps(fps)
    T = planar_run.t[-1]
    K = math.floor(T * rate / speed + 1e-9) + 1
    with Image.open(out) as im:
        assert im.n_frames == K
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
    # video length = frames / rate: the run's T / speed to within one frame
    assert sum(durations) / 1000 == pytest.approx(K / rate, abs=1e-9)
    assert abs(K / rate - T / speed) <= 1 / rate + 1e-9
    frames = iio.mimread(out)
    assert len(frames) == K
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).sum() > 0  # it moves


def test_mp4_decodes_with_the_expected_frames_and_duration(planar_run, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    out = planar_run.animate(tmp_path / "arm.mp4", fps=25, speed=0.5)
    K = len(frame_times(0.0, planar_run.t[-1], 25, 0.5))
    assert K == math.floor(0.6 * 25 / 0.5 + 1e-9) + 1
    r = iio.get_reader(out, format="FFMPEG")
    try:
        meta = r.get_meta_data()
        assert r.count_frames() == K
        assert meta["fps"] == pytest.approx(25)
        assert meta["size"] == (768, 576)
        assert meta["duration"] == pytest.approx(K / 25, abs=0.05)
    finally:
        r.close()


def test_spatial_animation_in_3d(spatial_run, tmp_path):
    out = spatial_run.animate(tmp_path / "sp.gif", fps=10, size=(320, 240), dpi=50)
    frames = iio.mimread(out)
    assert len(frames) == math.floor(spatial_run.t[-1] * 10 + 1e-9) + 1
    assert np.std(frames[len(frames) // 2][..., :3]) > 10


def test_bad_animation_arguments(planar_run, tmp_path):
    with pytest.raises(ConfigError, match=".gif or an .mp4"):
        planar_run.animate(tmp_path / "a.avi")
    with pytest.raises(ConfigError, match="--speed"):
        planar_run.animate(tmp_path / "a.gif", speed=0)
    assert list(tmp_path.iterdir()) == []


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "passivearm", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("command,out", [("animate", "arm.gif"), ("view", "page.html")])
def test_cli_bad_input_exit_2_one_line_no_output(planar_run, tmp_path, command, out):
    good = planar_run.to_npz(tmp_path / "run.npz")
    raw = Path(good).read_bytes()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    with zipfile.ZipFile(tmp_path / "other.npz", "w") as z:  # a zip, not a run
        z.writestr("x.npy", b"")
    cases = [("missing.npz", None, "does not exist"),
             ("trunc.npz", None, "not a complete passivearm run file"),
             ("other.npz", None, "not a complete passivearm run file"),
             ("run.npz", "spatial6_failed.xml", "joints ['phi', 'psi']"),
             ("run.npz", "nonexistent.urdf", "no such file")]
    for run, arm, why in cases:
        args = [command, run, "--out", out] + (["--arm", arm] if arm else [])
        r = _cli(*args, cwd=tmp_path)
        assert r.returncode == 2, (args, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and why in lines[0], (args, r.stderr)
        assert not (tmp_path / out).exists()
        assert not [p for p in tmp_path.iterdir() if ".part" in p.name]


def test_cli_refuses_a_planar_arm_with_other_links(planar_run, tmp_path):
    """Same joint names, another arm: the run's link lengths decide."""
    from passivearm.model.planar import PlanarArm

    other = PlanarArm([1, 1], [0.5, 0.2], passive=["psi"], joint_names=["phi", "psi"])
    with pytest.raises(ModelError, match="another arm"):
        RunDrawing.from_result(planar_run, other)


def test_cli_animate_and_view_write_their_files(planar_run, tmp_path):
    planar_run.to_npz(tmp_path / "run.npz")
    r = _cli("animate", "run.npz", "--out", "arm.gif", "--fps", "10", "--width", "320",
             "--height", "240", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert len(iio.mimread(tmp_path / "arm.gif")) == 7  # 0.6 s at 10 fps: 0, 0.1, .., 0.6
    r = _cli("view", "run.npz", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    page = (tmp_path / "run_viewer.html").read_text()
    assert "<script id='run-data'" in page and "http" not in page.split("<script")[0]
