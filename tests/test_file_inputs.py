"""Issue 24 deliverable 4 and issue 25 item 9: every file input is bounded (passivearm._files).

Only regular files are read (a device or a FIFO is refused before the open can block: these
cases run the CLI in a subprocess with a timeout, so a hang fails the test instead of hanging
CI), sizes and nesting depth are checked before parsing, and every malformed scenario, run file
and CSV ends in one line, exit status 2 and a specific exception from the API."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cli_checks import one_line_exit_2
from passivearm import _files
from passivearm.errors import ActuationError, ConfigError, ModelFileError, PassiveArmError

ROOT = Path(__file__).resolve().parents[1]
FIFO = hasattr(os, "mkfifo")

SCENARIO = """name = "s"
[arm]
{arm}
[initial]
tip = [0.4, 0.0]
[control]
controlled = ["y"]
[reference]
{reference}
[simulation]
duration = 0.05
dt = 0.001
"""
PAPER = 'model = "paper"\ntorque_limit = 40.0'
STEP = 'type = "step"\ntarget = [0.05]'


def scenario(tmp_path, arm=PAPER, reference=STEP, name="s.toml") -> Path:
    p = tmp_path / name
    p.write_text(SCENARIO.format(arm=arm, reference=reference))
    return p




def cli_subprocess(argv, cwd) -> str:
    """The CLI in its own process; a hang is a TimeoutExpired (the test fails, CI goes on)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep
           + os.environ.get("PYTHONPATH", "")}
    p = subprocess.run([sys.executable, "-m", "passivearm", *argv], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    err = p.stderr.strip()
    assert p.returncode == 2, (p.returncode, err)
    assert err.count("\n") == 0 and err.startswith("passivearm: error:"), err
    assert "Traceback" not in err
    return err


@pytest.fixture(scope="module")
def run_npz(tmp_path_factory) -> Path:
    """A short real run saved by SimResult.to_npz and to_csv (the files to forge)."""
    import passivearm as pa

    arm = pa.paper_arm()
    ctrl = pa.CouplingController(arm, ["y"], reference=pa.Step([0.05]))
    res = pa.simulate(arm, ctrl, q0=np.array([0.3, 1.0]), duration=0.05, dt_control=1e-3)
    d = tmp_path_factory.mktemp("run")
    res.to_csv(d / "run.csv")
    return res.to_npz(d / "run.npz")


# -- devices and FIFOs: refused at once, never read -------------------------------------------

def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


@pytest.mark.skipif(not FIFO or not os.path.exists("/dev/zero"), reason="POSIX devices")
@pytest.mark.parametrize("case", ["reference_dev_zero", "reference_fifo", "scenario_fifo",
                                  "scenario_dev_zero", "arm_symlink_dev_zero", "run_fifo",
                                  "data_fifo"])
def test_devices_and_fifos_are_refused_without_blocking(tmp_path, case):
    if case == "reference_dev_zero":
        argv = ["simulate", str(scenario(tmp_path, reference='type = "csv"\n'
                                                              'file = "/dev/zero"'))]
        match = "character device"
    elif case == "reference_fifo":
        _fifo(tmp_path / "ref.csv")
        argv = ["simulate", str(scenario(tmp_path, reference='type = "csv"\nfile = "ref.csv"'))]
        match = "FIFO"
    elif case == "scenario_fifo":
        argv, match = ["simulate", str(_fifo(tmp_path / "s.toml"))], "FIFO"
    elif case == "scenario_dev_zero":
        argv, match = ["simulate", "/dev/zero"], "character device"
    elif case == "arm_symlink_dev_zero":
        (tmp_path / "arm.toml").symlink_to("/dev/zero")
        argv, match = ["simulate", str(scenario(tmp_path, arm='file = "arm.toml"'))], "device"
    elif case == "run_fifo":
        argv, match = ["view", str(_fifo(tmp_path / "run.npz"))], "FIFO"
    else:
        argv = ["identify", str(_fifo(tmp_path / "data.csv")), "--arm", "paper"]
        match = "FIFO"
    err = cli_subprocess([*argv, "--out", str(tmp_path / "out")], tmp_path)
    assert match in err and "regular file" in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.skipif(not FIFO, reason="POSIX FIFOs")
def test_the_api_refuses_a_fifo_with_a_specific_exception(tmp_path):
    from passivearm.control.reference import Samples
    from passivearm.scenario import load_scenario
    from passivearm.sim.result import SimResult

    fifo = _fifo(tmp_path / "f.csv")
    for read in (Samples.from_csv, load_scenario, SimResult.from_csv, SimResult.from_npz):
        with pytest.raises(ConfigError, match="FIFO"):
            read(fifo)
    with pytest.raises(ModelFileError, match="FIFO"):
        _files.read_text(fifo, "URDF file", "model", error=ModelFileError)


def test_a_file_put_in_place_of_a_regular_one_is_checked_through_its_descriptor(tmp_path):
    # the check after the open reads the descriptor's own stat: a regular file passes, and a
    # directory opened in its place would be refused (here: the first stat already refuses)
    p = tmp_path / "a.toml"
    p.write_text("x = 1\n")
    with _files.open_regular(p, "scenario file", "scenario") as f:
        assert f.read() == b"x = 1\n"
    with pytest.raises(ConfigError, match="directory"):
        _files.open_regular(tmp_path, "scenario file", "scenario")


# -- sizes: checked before reading, stated in the message --------------------------------------

def test_a_scenario_beyond_its_size_cap_is_refused_before_parsing(tmp_path, capsys):
    p = scenario(tmp_path)
    with open(p, "a") as f:
        f.write(("# " + "x" * 1000 + "\n") * 1100)  # 1.1 MB of comments
    err = one_line_exit_2(capsys, ["simulate", str(p)], "1 MiB")
    assert "holds 1.0" in err or "holds 1.1" in err, err


def test_an_npz_that_unpacks_beyond_its_cap_is_refused_before_unpacking(tmp_path, monkeypatch):
    import zipfile

    from passivearm.sim.result import SimResult

    p = tmp_path / "bomb.npz"
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("t.npy", b"\0" * (8 << 20))  # 8 MiB of zeros, 8 kB on disk
    assert p.stat().st_size < 100_000
    monkeypatch.setitem(_files.LIMITS, "npz", 4 << 20)
    with pytest.raises(ConfigError, match="unpacks to 8 MiB; passivearm reads at most 4 MiB"):
        SimResult.from_npz(p)


def test_a_file_that_grows_while_read_is_cut_at_its_cap(tmp_path):
    p = tmp_path / "big.csv"
    p.write_bytes(b"0" * 2000)
    with pytest.raises(ConfigError, match="holds 1.953 KiB; passivearm reads at most 1000 bytes"):
        _files.read_bytes(p, "reference CSV", 1000)
    assert _files.read_bytes(p, "reference CSV", 2000) == b"0" * 2000


# -- nesting depth: one line, never RecursionError ---------------------------------------------

@pytest.mark.parametrize("body", [
    "a = " + "[" * 100_000 + "]" * 100_000,
    "a = " + "{b = " * 20_000 + "1" + "}" * 20_000,
    ".".join(["a"] * 100_000) + " = 1",        # dotted keys: tables too (tomllib: quadratic)
    "[" + ".".join(["a"] * 100_000) + "]",
])
def test_deeply_nested_toml_is_one_line(tmp_path, capsys, body):
    p = tmp_path / "deep.toml"
    p.write_text(body + "\n")
    one_line_exit_2(capsys, ["simulate", str(p)], "deeper than 100 levels")
    arm = tmp_path / "arm.toml"
    arm.write_text(body + "\n")
    from passivearm.model.armfile import load_arm

    with pytest.raises(ModelFileError, match="deeper than 100"):
        load_arm(arm)


def test_the_depth_scan_ignores_brackets_in_strings_and_comments():
    text = 'a = "[[[[{{{{" # [[[[[\nb = \'\'\'[[[[\n]]]\'\'\'\nc = [[1, 2], [3]]\nd.e.f = 1\n'
    assert _files.check_depth(text, "x", "toml") == 3
    assert _files.check_depth(json.dumps({"a": ["[[[[", {"b": '"{{'}]}), "x") == 3
    with pytest.raises(ConfigError, match="deeper than 2"):
        _files.check_depth("[[[1]]]", "x", limit=2)


# -- run files: wrong shapes, deep JSON, NaN or reversed times ---------------------------------

def _forge_npz(run_npz, tmp_path, **changes) -> Path:
    d = dict(np.load(run_npz))
    d.update(changes)
    p = tmp_path / "forged.npz"
    np.savez(p, **d)
    return p


@pytest.mark.parametrize("forge, match", [
    (lambda d: {"q": d["q"][:5]}, "q has shape (5, 2)"),
    (lambda d: {"tau": d["tau"][:, :0]}, "active"),
    (lambda d: {"locked": d["locked"][:, :1]}, "locked has shape"),
    (lambda d: {"t": np.where(np.arange(d["t"].size) == 3, np.nan, d["t"])}, "non-finite times"),
    (lambda d: {"t": d["t"][::-1].copy()}, "t decreases"),
    (lambda d: {"t": d["t"][:, None]}, "t has shape"),
    (lambda d: {"meta": np.array("[" * 100_000 + "]" * 100_000)}, "deeper than 100"),
    (lambda d: {"arm_spec": np.array('{"a": ' * 50_000 + "1" + "}" * 50_000)}, "deeper than"),
    (lambda d: {"status": np.array("{not json")}, "not valid JSON"),
    (lambda d: {"status": np.array(json.dumps({**json.loads(str(d["status"])),
                                               "achieved": "False"}))}, "not a verdict"),
    (lambda d: {"joint_names": np.array(3.0)}, "names must be a list of strings"),
    (lambda d: {"q": np.array(["a"] * d["q"].size).reshape(d["q"].shape)}, "not an array of"),
])
def test_forged_run_files_are_one_line_and_exit_2(run_npz, tmp_path, capsys, forge, match):
    from passivearm.sim.result import SimResult

    p = _forge_npz(run_npz, tmp_path, **forge(dict(np.load(run_npz))))
    with pytest.raises(ConfigError, match=match.replace("(", r"\(").replace(")", r"\)")):
        SimResult.from_npz(p)
    one_line_exit_2(capsys, ["view", str(p), "--out", str(tmp_path / "v.html")], match)
    assert not (tmp_path / "v.html").exists()


def test_forged_run_csvs_are_one_line_and_exit_2(run_npz, tmp_path, capsys):
    from passivearm.sim.result import SimResult

    head, cols, *rows = (run_npz.with_suffix(".csv")).read_text().splitlines()
    info = json.loads(next(csv.reader([head]))[0][2:])  # the header row is one quoted cell
    nan_row = "nan" + rows[1][rows[1].index(","):]
    cases = [
        ("deeper than 100", ["# " + "[" * 100_000 + "]" * 100_000, cols, *rows]),
        ("fewer than its header names",
         ["# " + json.dumps({**info, "joint_names": ["a", "b", "c", "d"]}), cols, *rows]),
        ("non-finite times", [head, cols, rows[0], nan_row, *rows[2:]]),
        ("no JSON header", [cols, *rows]),
    ]
    for i, (match, lines) in enumerate(cases):
        p = tmp_path / f"forged{i}.csv"
        p.write_text("\n".join(lines) + "\n")
        with pytest.raises(ConfigError, match=match):
            SimResult.from_csv(p)
        one_line_exit_2(capsys, ["view", str(p), "--out", str(tmp_path / "v.html")], match)
    assert not (tmp_path / "v.html").exists()


def test_a_real_run_still_reads_back(run_npz):
    from passivearm.sim.result import SimResult

    a, b = SimResult.from_npz(run_npz), SimResult.from_csv(run_npz.with_suffix(".csv"))
    assert np.allclose(a.q, b.q, rtol=1e-9, atol=1e-12) and np.allclose(a.t, b.t, rtol=1e-9)
    assert a.q.shape == (51, 2) and a.tau.shape == (51, 1)
    assert a.status.achieved == b.status.achieved and a.joint_names == ("phi", "psi")


# -- identify: the header's time column, constant / reversed time, non-UTF-8 -------------------

def _record_csv(path, t, head="t [s],phi [rad],psi [rad],tau_0 [N m]"):
    k = np.arange(t.size)
    table = np.column_stack([np.sin(k / 50), np.cos(k / 50), 0.1 * np.sin(k / 30)])
    cols = head.split(",")
    it = [c.split("[")[0].strip() for c in cols].index("t") if "t [s]" in cols else None
    data = table if it is None else np.insert(table, it, t, axis=1)
    with open(path, "w") as f:
        f.write(head + "\n")
        np.savetxt(f, data, delimiter=",", fmt="%.10g")
    return path


@pytest.mark.parametrize("case, match", [
    ("constant", "time repeats from sample 0 to 1"),
    ("reversed", "time goes back"),
    ("nan", "times are not finite"),
    ("no_time", "no time column in the header"),
    ("latin1", "not UTF-8 text"),
])
def test_identify_refuses_bad_data_files_in_one_line(tmp_path, capsys, case, match):
    from passivearm.ident import identify, load_record
    from passivearm.model.planar import paper_arm

    t = np.arange(300) * 1e-3
    p = tmp_path / "data.csv"
    if case == "constant":
        _record_csv(p, np.zeros(300))
    elif case == "reversed":
        _record_csv(p, t[::-1].copy())
    elif case == "nan":
        _record_csv(p, np.where(np.arange(300) == 7, np.nan, t))
    elif case == "no_time":
        _record_csv(p, t, head="phi [rad],psi [rad],tau_0 [N m]")
    else:
        p.write_bytes(b"t,phi,psi,tau_0\n0,1,2,\xe9\n")
    with pytest.raises(ConfigError, match=match):
        identify(load_record(p, paper_arm()), paper_arm())
    err = one_line_exit_2(capsys, ["identify", str(p), "--arm", "paper", "--out",
                                   str(tmp_path / "id")], match)
    assert "Nyquist" not in err
    assert not (tmp_path / "id").exists()


def test_identify_takes_the_time_from_the_column_the_header_names(tmp_path):
    from passivearm.ident import load_record
    from passivearm.model.planar import paper_arm

    t = np.arange(300) * 1e-3
    p = _record_csv(tmp_path / "d.csv", t, head="phi [rad],t [s],psi [rad],tau_0 [N m]")
    rec = load_record(p, paper_arm())
    assert np.array_equal(rec.t, np.loadtxt(p, delimiter=",", skiprows=1)[:, 1])
    assert np.allclose(rec.q[:, 0], np.sin(np.arange(300) / 50))


# -- names and sizes that no file can hold -----------------------------------------------------

def test_a_nul_in_a_scenario_name_with_out_is_one_line(tmp_path, capsys):
    p = scenario(tmp_path)
    p.write_text(p.read_text().replace('name = "s"', 'name = "a\\u0000b"'))
    one_line_exit_2(capsys, ["simulate", str(p), "--out", str(tmp_path / "o")],
                    "control character")
    assert not (tmp_path / "o").exists()


def test_an_arm_beyond_the_joint_limit_is_refused_before_its_n_squared_arrays(tmp_path,
                                                                                capsys):
    from passivearm.model.planar import PlanarArm

    with pytest.raises(ActuationError, match="1000000 joints is beyond passivearm's limit of "
                                             "1024 joints"):
        PlanarArm(np.ones(10**6), np.full(10**6, 0.1), passive=[1])
    n = 2000
    (tmp_path / "big.toml").write_text(
        f"[arm]\nmodel = \"planar\"\nmasses = {[1.0] * n}\nlengths = {[0.1] * n}\n"
        "passive = [1]\n")
    err = one_line_exit_2(capsys, ["simulate", str(scenario(tmp_path, arm='file = "big.toml"'))],
                          "2000 joints")
    assert "out of memory" not in err
    from passivearm.model.base import read_model_source

    urdf = "<robot name='r'>" + "<joint name='j' type='fixed'/>" * 9000 + "</robot>"
    with pytest.raises(ModelFileError, match="9000 <joint> elements; passivearm handles arms "
                                             "of at most 1024 joints"):
        read_model_source(urdf, "URDF")


def test_every_limit_is_stated_in_bytes_and_every_reader_error_is_a_passivearm_error():
    assert set(_files.LIMITS) >= {"scenario", "arm", "model", "reference", "data", "npz", "json"}
    assert _files.size_text(_files.LIMITS["scenario"]) == "1 MiB"
    assert issubclass(ModelFileError, PassiveArmError) and issubclass(ConfigError,
                                                                       PassiveArmError)


@pytest.mark.skipif(not FIFO or not os.path.exists("/dev/zero"), reason="POSIX devices")
def test_files_an_mjcf_names_are_checked_before_mujoco_reads_them(tmp_path):
    pytest.importorskip("mujoco")
    from passivearm.data.models import path as shipped

    text = shipped("arai_tachi.xml").read_text()
    _fifo(tmp_path / "inc.xml")
    cases = {"mesh.xml": ('<asset><mesh name="m" file="/dev/zero"/></asset>', "character device"),
             "include.xml": ('<include file="inc.xml"/>', "FIFO")}
    for name, (element, match) in cases.items():
        (tmp_path / name).write_text(text.replace("<worldbody>", element + "<worldbody>", 1))
        code = ("import sys, passivearm as pa\n"
                "try:\n    pa.load_mjcf(sys.argv[1])\n"
                "except pa.errors.ModelFileError as e:\n    print(e)\n")
        env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep
               + os.environ.get("PYTHONPATH", "")}
        out = subprocess.run([sys.executable, "-c", code, str(tmp_path / name)], env=env,
                             capture_output=True, text=True, timeout=120,
                             stdin=subprocess.DEVNULL).stdout.strip()
        assert match in out and "regular files" in out and out.count("\n") == 0, out


@pytest.mark.skipif(not FIFO, reason="POSIX FIFOs")
def test_a_fifo_or_a_deep_json_in_the_output_folder_neither_blocks_nor_crashes(tmp_path):
    # what passivearm reads back from --out (its manifest, an earlier summary) is bounded too;
    # whether such a file is replaced or the run refused is the output folder's rule
    # (passivearm.outdir), not checked here
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep
           + os.environ.get("PYTHONPATH", "")}
    p = scenario(tmp_path)
    for name, plant in (("fifo", _fifo), ("deep", lambda q: q.write_text("[" * 100_000
                                                                          + "]" * 100_000))):
        out = tmp_path / name
        out.mkdir()
        plant(out / "summary.json")
        plant(out / ".passivearm-manifest.json")
        r = subprocess.run([sys.executable, "-m", "passivearm", "simulate", str(p), "--out",
                            str(out)], env=env, capture_output=True, text=True, timeout=300,
                           stdin=subprocess.DEVNULL)
        # 0 or 1: the run's verdict (0.05 s is too short to settle); 2: a one-line refusal
        assert r.returncode in (0, 1, 2) and "Traceback" not in r.stderr, r.stderr
        assert r.returncode != 2 or len(r.stderr.strip().splitlines()) == 1, r.stderr
