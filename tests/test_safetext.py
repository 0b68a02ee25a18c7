"""Issue 24 deliverable 1 (and issue 25's CSV names): no name in a shared file becomes code.

Two layers, each tested on its own. The check (:func:`passivearm.safetext.check_name`):
every surface that reads names (parameter table, scenario, URDF, MJCF, run file, CSV)
refuses a hostile one in one line naming the character, the name and the file, exit 2 on
the command line, while every URDF and MJCF of example-robot-data and of the shipped models
passes. The escaping: with the check switched off (names that reach the writers some other
way, or a model path, which is not a name), the exported C, the C backend of
``compiled_law``, the generated Python of the chain rollouts and the viewer page in headless
Chromium are built and loaded, and the marker file that each payload would create does not
appear; a positive control runs the same payload unescaped and sees the marker, so the
tests can fail.
"""

from __future__ import annotations

import ast
import ctypes
import dataclasses
import io
import json
import shutil
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from passivearm import safetext
from passivearm.errors import UnsafeNameError
from passivearm.safetext import (
    c_comment,
    c_string,
    check_name,
    csv_row,
    file_name,
    py_string,
    read_csv_row,
    script_json,
)

MODELS = Path(__file__).resolve().parents[1] / "src" / "passivearm" / "data" / "models"
ERD = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data"
CC = shutil.which("gcc") or shutil.which("cc")

#: names a hostile file would use, one per trick (comment terminators, backslash-newline
#: splices, triple quotes, quotes, '#', NUL, </script>, HTML that runs script)
HOSTILE = [
    'x */ int system(const char *); __attribute__((constructor)) static void p(void) '
    '{ system("touch m"); } /* ',
    "a *\\\n/ evil /\\\n* b",
    'tip""" if __import__("os").system("touch m") else """',
    "it's", 'say "hi"', "back\\slash", "a\x00b", "line\nbreak", "cr\rx", "tab\tx",
    "</script><script>pwn()</script>", "<img src=x onerror=pwn()>", "<svg onload=pwn()>",
    "a /* b", "x\u2028y", "rtl\u202eoverride",
]


# -- the check -------------------------------------------------------------------------------

@pytest.mark.parametrize("name", HOSTILE)
def test_the_check_refuses_each_trick_in_one_line_naming_it(name):
    with pytest.raises(UnsafeNameError) as e:
        check_name(name, "joint name", "arm.toml")
    msg = str(e.value)
    assert "\n" not in msg and "\r" not in msg and "\x00" not in msg
    assert msg.startswith("arm.toml: joint name ")
    assert "U+" in msg or "'/*'" in msg or "'*/'" in msg


@pytest.mark.parametrize("name", ["phi", "link_0.0", "LFoot/FSR/CenterFront_sensor",
                                  "base_link-base_fixed_joint", "${prefix}link_eef",
                                  "left hip (pitch)", "Gelenk_ä", "関節1", "tip.x", "=1+2",
                                  "j,1", "../up", "#3", "-x"])
def test_names_real_files_use_pass(name):
    assert check_name(name) == name


#: names the check accepts (real files use such characters); the writers escape them
ACCEPTED = ["#3", "=1+2", "../../up", "@sum", "-x", "a,b"]


@pytest.mark.parametrize("name", ACCEPTED)
def test_accepted_tricks_pass_and_are_escaped_where_written(name):
    assert check_name(name) == name
    assert read_csv_row(io.StringIO(csv_row([name]))) == [name]
    raw = csv_row([name]).rstrip("\n").strip('"')
    assert not raw.startswith(("=", "+", "@", "-"))  # a spreadsheet reads text
    assert "/" not in file_name(name) and not file_name(name).startswith(".")


def _public_model_files():
    files = sorted(MODELS.glob("*.urdf")) + sorted(MODELS.glob("*.xml"))
    if ERD.is_dir():
        files += sorted(ERD.rglob("*.urdf")) + sorted(ERD.rglob("*.xml"))
    return files


def test_every_public_robot_file_passes_the_check():
    """Every URDF and MJCF of example-robot-data and the shipped models: the names of their
    robots, links, joints (URDF) and joints, bodies, sites (MJCF) pass, as the loaders
    check them."""
    from passivearm.model.urdf import check_xml_names

    mujoco = pytest.importorskip("mujoco")
    from passivearm.model.mjcf import check_model_names

    checked = 0
    for p in _public_model_files():
        try:
            root = ET.parse(p).getroot()
        except ET.ParseError:  # a xacro leftover: its name attributes as text
            import re

            for m in re.finditer(r'\bname="([^"]*)"', p.read_text(errors="replace")):
                check_name(m.group(1), "name", str(p))
            checked += 1
            continue
        if root.tag == "robot":
            check_xml_names(root, str(p))
            checked += 1
        elif root.tag == "mujoco":
            try:
                model = mujoco.MjModel.from_xml_path(str(p))
            except ValueError:  # a file that includes missing assets
                continue
            check_model_names(model, str(p))
            checked += 1
    assert checked >= (6 if not ERD.is_dir() else 60), checked


# -- each surface refuses, in one line ---------------------------------------------------------

PAYLOAD = 'tip""" if __import__("os").system("touch m") else """'

#: one name per trick the check refuses (every surface below is fed each of them)
REFUSED = {
    "comment": 'x */ int system(const char *); __attribute__((constructor)) static void '
               'p(void) { system("touch m"); } /* ',
    "splice": "a *\\\n/ evil /\\\n* b",
    "triple-quote": PAYLOAD,
    "quote": "it's",
    "nul": "a\x00b",
    "script": "</script><script>pwn()</script>",
    "img": "<img src=x onerror=pwn()>",
    "svg": "<svg onload=pwn()>",
}


def _one_line(capsys, argv, *, where):
    from passivearm.cli import main

    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert err.count("\n") == 0 and "Traceback" not in err, err
    assert "U+0022" in err and where in err, err
    return err


@pytest.mark.parametrize("trick", REFUSED)
def test_parameter_table_refuses_a_hostile_joint_name(tmp_path, trick):
    from passivearm.model.armfile import load_arm

    f = tmp_path / "arm.toml"
    f.write_text("[arm]\nmasses = [1.0, 1.0]\nlengths = [0.3, 0.3]\n"
                 f"joint_names = [{json.dumps(REFUSED[trick])}, \"q2\"]\n"
                 "passive = [\"q2\"]\n")
    with pytest.raises(UnsafeNameError, match=r"arm\.toml: arm\.joint_names entry"):
        load_arm(f)


def test_parameter_table_arm_name_and_constructor():
    from passivearm import PlanarArm

    with pytest.raises(UnsafeNameError, match="PlanarArm: joint name"):
        PlanarArm([1, 1], [0.3, 0.3], passive=["b"], joint_names=["a\n", "b"])
    with pytest.raises(UnsafeNameError, match="PlanarArm: arm name"):
        PlanarArm([1, 1], [0.3, 0.3], passive=[1], name="x */ y")


SCENARIO = """
name = {name}
[arm]
model = "planar"
masses = [1.0, 1.0]
lengths = [0.3, 0.3]
joint_names = {joints}
passive = {passive}
[initial]
q = [0.3, 0.9]
[control]
controlled = {controlled}
[reference]
type = "step"
target = [0.05]
[simulation]
duration = 0.01
"""


@pytest.mark.parametrize("field", ["name", "joints", "controlled"])
def test_scenario_refuses_hostile_names_exit_2(tmp_path, capsys, field):
    values = dict(name='"s"', joints='["a", "b"]', passive='["b"]', controlled='["y"]')
    values[field] = (json.dumps(PAYLOAD) if field == "name"
                     else json.dumps([PAYLOAD, "b"] if field == "joints" else [PAYLOAD]))
    if field == "joints":
        values["passive"] = '["b"]'
    f = tmp_path / "s.toml"
    f.write_text(SCENARIO.format(**values))
    out = tmp_path / "out"
    _one_line(capsys, ["simulate", str(f), "--out", str(out)], where="s.toml")
    assert not (tmp_path / "m").exists() and not out.exists()


def _renamed(src: Path, old: str, new: str, tmp_path: Path, suffix: str) -> Path:
    root = ET.parse(src).getroot()
    for el in root.iter():
        for k, v in el.attrib.items():
            if v == old:
                el.set(k, new)
    out = tmp_path / f"model{suffix}"
    out.write_text(ET.tostring(root, encoding="unicode"))
    return out


#: XML cannot hold a NUL at all (its parser refuses the file before any name is read)
XML_REFUSED = [k for k in REFUSED if k != "nul"]


@pytest.mark.parametrize("trick", XML_REFUSED)
def test_urdf_refuses_a_hostile_link_or_joint_name(tmp_path, trick):
    pytest.importorskip("pinocchio")
    from passivearm.model.urdf import load_urdf

    for old in ("psi", "tip"):
        f = _renamed(MODELS / "arai_tachi.urdf", old, REFUSED[trick], tmp_path, ".urdf")
        with pytest.raises(UnsafeNameError, match=r"model\.urdf: <(joint|link) name>"):
            load_urdf(f)


def test_crosscheck_and_export_c_cli_refuse_a_hostile_urdf_exit_2(tmp_path, capsys):
    pytest.importorskip("pinocchio")
    f = _renamed(MODELS / "arai_tachi.urdf", "psi", PAYLOAD, tmp_path, ".urdf")
    _one_line(capsys, ["crosscheck", "--model", str(f), "--states", "2"], where="model.urdf")
    out = tmp_path / "export"
    _one_line(capsys, ["export-c", "--arm", str(f), "--controlled", "tip.y", "--out",
                       str(out)], where="model.urdf")
    assert not out.exists()


@pytest.mark.parametrize("trick", XML_REFUSED)
@pytest.mark.parametrize("old", ["psi", "tip"])
def test_mjcf_refuses_a_hostile_joint_or_site_name(tmp_path, trick, old):
    pytest.importorskip("mujoco")
    from passivearm.model.mjcf import load_mjcf

    f = _renamed(MODELS / "arai_tachi.xml", old, REFUSED[trick], tmp_path, ".xml")
    with pytest.raises(UnsafeNameError, match=r"model\.xml: <(joint|site|body) name> "):
        load_mjcf(f)


@pytest.fixture(scope="module")
def run():
    from passivearm import CouplingController, Step, paper_arm, simulate

    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05], initial=[0.0]))
    return simulate(arm, ctrl, q0=arm.inverse_kinematics(0.4, 0.0), duration=0.05)


@pytest.mark.parametrize("trick", REFUSED)
@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_run_file_with_hostile_names_is_refused(run, tmp_path, suffix, trick):
    from passivearm import SimResult

    for field, names in (("joint name", dict(joint_names=("phi", REFUSED[trick]))),
                         ("coordinate name", dict(coord_names=("x", REFUSED[trick])))):
        bad = dataclasses.replace(run, arm_spec=None, **names)
        f = tmp_path / f"run{suffix}"
        bad.to_npz(f) if suffix == ".npz" else bad.to_csv(f)
        with pytest.raises(UnsafeNameError, match=rf"run file .*run\..*: {field}"):
            SimResult.load(f)


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_view_cli_refuses_a_hostile_run_file_exit_2(run, tmp_path, capsys, suffix):
    bad = dataclasses.replace(run, joint_names=("phi", PAYLOAD), arm_spec=None)
    f = tmp_path / f"run{suffix}"
    bad.to_npz(f) if suffix == ".npz" else bad.to_csv(f)
    _one_line(capsys, ["view", str(f), "--arm", "paper", "--out", str(tmp_path / "v.html")],
              where="run")
    assert not (tmp_path / "v.html").exists()


@pytest.mark.parametrize("trick", REFUSED)
def test_identify_csv_with_a_hostile_column_is_refused(tmp_path, trick):
    from passivearm import paper_arm
    from passivearm.ident.estimate import load_record

    f = tmp_path / "data.csv"
    f.write_text(csv_row(["t [s]", "phi [rad]", "psi [rad]", "tau_0 [N m]", REFUSED[trick]])
                 + "0,0,0,0,0\n0.001,0,0,0,0\n")
    with pytest.raises(UnsafeNameError, match=r"data\.csv: column name"):
        load_record(f, paper_arm())


def test_legitimate_odd_names_work_end_to_end(tmp_path, capsys):
    """Names the check accepts ('#', '=' formulas, '../', '@', '-', ',') run through
    `passivearm simulate`: every output stays in the folder (none named after a joint),
    the CSV's header cells that start a formula carry the ' prefix, the run reads back
    with the same names, and the viewer page holds them as text."""
    from passivearm import SimResult
    from passivearm.cli import main

    joints = ["=1+2", "../../up"]
    f = tmp_path / "s.toml"
    f.write_text(SCENARIO.format(name='"odd"', joints=json.dumps(joints),
                                 passive=json.dumps([joints[1]]), controlled='["y"]'))
    out = tmp_path / "out"
    rc = main(["simulate", str(f), "--out", str(out)])
    assert rc in (0, 1), capsys.readouterr().err
    written = {p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()}
    assert all(p.parts[0] in ("s.toml", "out") for p in written), written
    assert not (tmp_path.parent / "up").exists()
    import csv

    with open(out / "odd.csv", newline="") as fh:
        rows = [next(csv.reader(fh)) for _ in range(2)]
    assert "'=1+2 [rad]" in rows[1] and "../../up [rad]" in rows[1]
    back = SimResult.from_csv(out / "odd.csv")
    assert list(back.joint_names) == joints
    assert SimResult.from_npz(out / "odd.npz").joint_names == tuple(joints)
    page = (out / "odd_viewer.html").read_text()
    assert '"joint_names":["=1+2","../../up"]' in page


# -- the escaping: C -------------------------------------------------------------------------

C_PAYLOADS = [
    # ends the comment and adds a constructor that runs when the library is loaded
    'x */ int system(const char *); __attribute__((constructor)) static void p1(void) '
    '{ system("touch {m}"); } /* ',
    # the same through backslash-newline splices (its repr looks harmless)
    'y *\\\n/ int system(const char *); __attribute__((constructor)) static void p2(void) '
    '{ system("touch {m}"); } /\\\n* ',
]


def _c_payload(i, marker):
    return C_PAYLOADS[i].replace("{m}", str(marker))


def _build_and_load(cc, src_dir, source, out):
    subprocess.run([cc, "-std=c99", "-fPIC", "-shared", "-I", str(src_dir),
                    str(src_dir / source), "-o", str(out), "-lm"], check=True,
                   capture_output=True)
    return ctypes.CDLL(str(out))


needs_cc = pytest.mark.skipif(CC is None, reason="needs a C compiler (apt-get install gcc)")


@needs_cc
@pytest.mark.parametrize("i", range(len(C_PAYLOADS)))
def test_positive_control_an_unescaped_c_payload_runs(tmp_path, i):
    marker = tmp_path / "marker"
    (tmp_path / "raw.c").write_text(f"/* {_c_payload(i, marker)} */\nint pa_x;\n")
    _build_and_load(CC, tmp_path, "raw.c", tmp_path / "raw.so")
    assert marker.exists()  # the payload is live: the tests below can fail


@needs_cc
@pytest.mark.parametrize("i, field", [(0, "arm name"), (1, "joint name")])
def test_exported_c_and_its_backend_never_run_a_name(tmp_path, monkeypatch, i, field):
    """Names that bypassed the check (switched off here) are comment text in the exported
    .h/.c, which pass the strict compile, load, and run nothing; the same for the C backend
    that compiled_law() builds and calls. (Each payload sits where it appears once in the
    header, so that unescaped it compiles and runs: the issue's attack.)"""
    pytest.importorskip("casadi")
    from passivearm import CouplingController, Step, paper_arm
    from passivearm.codegen.export import export_c
    from passivearm.control import compiled as spec_mod  # controller_spec checks the names

    marker = tmp_path / "marker"
    payload = _c_payload(i, marker)
    monkeypatch.setattr(spec_mod, "check_names", lambda names, *a, **k: tuple(names))
    monkeypatch.setenv("PASSIVEARM_C_CACHE", str(tmp_path / "cache"))
    arm = paper_arm()
    if field == "arm name":
        arm.name = payload
    else:
        arm.joint_names = (payload, "psi")
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05], initial=[0.0]))
    out = export_c(ctrl, tmp_path / "export", compile_check=False)
    _build_and_load(CC, out, "pa.c", tmp_path / "pa.so")
    assert not marker.exists(), "a joint name ran as C when the export was loaded"
    from passivearm.csource.build import check_compiles

    assert check_compiles(out, ["pa.c", "pa_f32.c", "example_loop.c"])  # -Werror -pedantic
    header = (out / "pa.h").read_text()
    assert "__attribute__((constructor))" in header  # the name is there, as text
    assert "*/ int system" not in header and "\\" not in header.split("#ifndef")[0]
    q0 = arm.inverse_kinematics(0.4, 0.0)
    law = ctrl.compiled_law(backend="c")
    tau, qdd, mu = law(q0, np.zeros(2), np.zeros(1))
    step = ctrl.compiled_step(backend="c")
    tau2, mu2 = step(0.0, q0, np.zeros(2))
    assert np.isfinite(mu) and np.isfinite(mu2)
    assert not marker.exists()


def test_c_comment_never_ends_nests_or_splices():
    for text in HOSTILE + ["*/", "/*", "??/", "a*", "*", "/", "\\"]:
        out = c_comment(text)
        assert out.isascii() and out.isprintable()
        assert "*/" not in out and "/*" not in out and "??" not in out and "\\" not in out
        # the comment cannot end where the next template character is '/' either
        assert not out.endswith("*") or text.endswith("*")


@needs_cc
def test_c_string_holds_the_exact_bytes(tmp_path):
    texts = HOSTILE + ["??/", "é", "\u2028", ""]
    body = "\n".join(f"    fputs({c_string(t)}, f); fputc(0, f);" for t in texts)
    src = tmp_path / "s.c"
    src.write_text("#include <stdio.h>\nint main(int argc, char **argv) {\n"
                   "    FILE *f = fopen(argv[1], \"wb\");\n" + body + "\n"
                   "    fclose(f);\n    return argc < 2;\n}\n")
    exe = tmp_path / "s"
    subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    "-Wno-overlength-strings", str(src), "-o", str(exe)], check=True,
                   capture_output=True)
    subprocess.run([str(exe), str(tmp_path / "out.bin")], check=True)
    got = (tmp_path / "out.bin").read_bytes().split(b"\0")[:-1]
    # a NUL ends fputs: compare up to the first NUL of each text
    assert got == [t.encode().split(b"\0")[0] for t in texts]


# -- the escaping: Python ----------------------------------------------------------------------

def test_py_string_is_a_literal_of_the_text():
    for text in HOSTILE + ['"""', "'''", "\\", "\\\n"]:
        lit = py_string(text)
        assert lit.isascii() and "\n" not in lit
        assert ast.literal_eval(lit) == text


def test_positive_control_an_unescaped_docstring_payload_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    f = tmp_path / "raw_mod.py"
    f.write_text(f'"""model of {PAYLOAD!r}."""\nX = 1\n')
    subprocess.run([sys.executable, str(f)], check=True, cwd=tmp_path)
    assert (tmp_path / "m").exists()


def test_chain_module_from_a_hostile_model_path_and_link_name_runs_nothing(tmp_path,
                                                                          monkeypatch):
    """The generated module of the compiled chain rollouts holds the model's path and the
    coordinate names in its docstring: a path holding the issue's payload (a path is not a
    name: never refused) and a link named so (the check switched off) are imported, and
    the payload's file does not appear."""
    pytest.importorskip("pinocchio")
    pytest.importorskip("casadi")
    from passivearm.model import urdf as urdf_mod
    from passivearm.model.symbolic.chain import chain_source, chain_terms

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("PASSIVEARM_GENERATED_DIR", str(tmp_path / "gen"))
    d = tmp_path / PAYLOAD  # a directory whose name is the payload
    d.mkdir()
    shutil.copy(MODELS / "arai_tachi.urdf", d / "arm.urdf")
    arm = urdf_mod.load_urdf(str(d / "arm.urdf"))
    coords = arm.coordinates(["tip.y"])
    chain_terms(arm, coords)  # writes and imports the module
    assert not (tmp_path / "m").exists(), "the model path ran as Python"
    text = chain_source(arm, coords)
    assert PAYLOAD in ast.literal_eval(text.splitlines()[0])

    monkeypatch.setattr(urdf_mod, "check_name", lambda name, *a, **k: name)
    f = _renamed(MODELS / "arai_tachi.urdf", "tip", PAYLOAD, tmp_path, ".urdf")
    arm2 = urdf_mod.load_urdf(str(f))
    coords2 = arm2.coordinates([PAYLOAD + ".y"])
    chain_terms(arm2, coords2)
    assert not (tmp_path / "m").exists()


# -- the escaping: HTML and the viewer in a real browser ---------------------------------------

def test_script_json_never_closes_the_script():
    obj = {"names": HOSTILE, "t": [0.0, 1.5]}
    text = script_json(obj)
    assert "<" not in text and ">" not in text and "\u2028" not in text
    assert json.loads(text) == obj


CHROMIUM = Path("/usr/bin/chromium")


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Chromium at /usr/bin/chromium")
def test_viewer_page_runs_no_name_in_headless_chromium(run, tmp_path):
    """Joint names, the arm name and the title that are HTML with script (the run built by
    the API, where the file check does not apply) are shown as text: the exposed function
    the payloads call (it creates the marker file) is never called while the page loads,
    plays and seeks; injecting the same HTML into the page does call it (the control)."""
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="pip install playwright (no browser download)")
    from passivearm import paper_arm
    from passivearm.viewer.html import write_viewer

    names = ("<svg onload=pwn()>", "<img src=x onerror=pwn()>")
    arm = paper_arm()
    arm.joint_names = names
    arm.name = "</script><script>pwn()</script>"
    res = dataclasses.replace(run, joint_names=names, arm_spec=None,
                              locked=np.ones_like(run.locked))
    page_file = write_viewer(res, tmp_path / "v.html", arm=arm,
                             title="<img src=x onerror=pwn()></title><script>pwn()</script>")
    marker = tmp_path / "marker"
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM),
                              args=["--no-sandbox", "--disable-gpu"])
        try:
            page = b.new_page()
            page.expose_function("pwn", lambda: marker.touch())
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(page_file.resolve().as_uri())
            page.wait_for_load_state("load")
            page.click("#play")
            page.wait_for_timeout(400)
            status = page.locator("#status").inner_text()
            assert not marker.exists(), "a name ran as script in the viewer"
            assert names[1] + ": brake LOCKED" in status
            assert page.locator("#status img, #status svg").count() == 0
            assert page.title().startswith("passivearm viewer: <img")
            assert not errors, errors
            page.evaluate("document.body.insertAdjacentHTML('beforeend', "
                          "'<img src=x onerror=pwn()>')")
            page.wait_for_timeout(500)
            assert marker.exists()  # the control: the payload does run when parsed as HTML
        finally:
            b.close()


# -- CSV ---------------------------------------------------------------------------------------

def test_csv_cells_quote_neutralise_formulas_and_read_back():
    cells = ["j,1", "a\nb", 'say "hi"', "=1+2", "+cmd", "-x", "@sum(A1)", "\tx", "'q",
             "plain", "-1.5", "1e-05", "nan", 1.5, -2, float("inf")]
    row = csv_row(cells)
    f = io.StringIO(row + "1,2\n")
    got = read_csv_row(f)
    assert got == [str(c) if not isinstance(c, float) else repr(c) if np.isfinite(c)
                   else str(c) for c in cells]
    assert f.read() == "1,2\n"
    import csv

    raw = next(csv.reader(io.StringIO(row)))
    for cell in raw:  # what a spreadsheet sees: no text cell starts a formula
        if cell[:1] in "=+-@\t":
            float(cell)  # only numbers do


def test_run_csv_with_commas_and_newlines_in_names_round_trips(run, tmp_path, monkeypatch):
    """Issue 25: joint names with commas round-trip through SimResult.to_csv/from_csv; a
    name with a newline (refused by the check when read) is still written as one quoted
    header cell, so the file's table stays readable (the CSV layer round-trips it)."""
    from passivearm import SimResult

    names = ("phi, left", "psi,right")
    res = dataclasses.replace(run, joint_names=names, arm_spec=None)
    back = SimResult.from_csv(res.to_csv(tmp_path / "r.csv"))
    assert back.joint_names == names
    np.testing.assert_allclose(back.q, run.q, rtol=1e-9, atol=1e-12)
    assert back.coord_names == run.coord_names

    nl = ("phi\nleft", "=psi")
    res = dataclasses.replace(run, joint_names=nl, arm_spec=None)
    path = res.to_csv(tmp_path / "nl.csv")
    import csv

    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[1][1] == "phi\nleft [rad]" and rows[1][2] == "'=psi [rad]"
    assert len(rows) == 2 + len(run.t) and all(len(r) == len(rows[1]) for r in rows[2:])
    monkeypatch.setattr(safetext, "name_problem", lambda name: None)
    assert SimResult.from_csv(path).joint_names == nl
    with open(path) as f:  # the first row is one quoted cell: the JSON as text
        first = next(csv.reader(f))
    assert len(first) == 1 and first[0].startswith("# {")


def test_file_name_is_one_plain_component():
    for text in ["../../etc/passwd", "..", ".hidden", "a/b", "a\\b", "x\x00y", "", "é"]:
        out = file_name(text)
        assert out and "/" not in out and "\\" not in out and not out.startswith(".")
        assert out.isascii() and "\x00" not in out


def test_markdown_cell_stays_one_cell_of_text():
    import re

    from passivearm.safetext import markdown_cell

    for text in HOSTILE + ["a | b", "|mu| <= 1", "x\\|y"]:
        out = markdown_cell(text)
        assert "\n" not in out and "\r" not in out
        assert not re.search(r"<[A-Za-z/!?]", out)
        for m in re.finditer(r"(\\*)\|", out):  # every pipe escaped (an odd run of \)
            assert len(m.group(1)) % 2 == 1, out
    assert markdown_cell("|mu| <= 1") == "\\|mu\\| <= 1"
