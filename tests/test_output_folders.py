"""An output folder is the user's (issue 24, deliverable 2): passivearm replaces or deletes
only files its own manifest proves it wrote (name, size, SHA-256), never reads a summary or a
foreign manifest to decide what to delete, refuses in one line (exit 2) where an output would
replace a file of the user's, keeps hidden files it did not create, and opens its lock without
following a link. Every case checks the user's files byte for byte, and that nothing appeared
outside the folder."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from cli_checks import one_line_exit_2
from passivearm.cli import main
from passivearm.outdir import (
    FORMAT,
    LOCK,
    MANIFEST,
    PENDING,
    STAGE_MARK,
    OutputError,
    OutputSet,
    file_digest,
    fingerprint,
)

THESIS = b"\\documentclass{article} my thesis, three years of work\n"

SCENARIO = """
name = "{name}"
[arm]
model = "paper"
torque_limit = 40.0
[initial]
tip = [0.4, 0.0]
[control]
controlled = ["y"]
[reference]
type = "step"
target = [0.05]
[simulation]
duration = 0.02
dt = 0.001
"""


def snapshot(root: Path) -> dict:
    """Every entry under ``root``, links not followed: {relative path: bytes, 'dir' or
    ('link', target)}."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(root))
            if p.is_symlink():
                out[rel] = ("link", os.readlink(p))
            elif p.is_dir():
                out[rel] = "dir"
            else:
                out[rel] = p.read_bytes()
    return out


def user_folder(tmp_path: Path, name="out") -> Path:
    out = tmp_path / name
    (out / "chapters").mkdir(parents=True)
    (out / "my_thesis.tex").write_bytes(THESIS)
    (out / "chapters" / "intro.tex").write_bytes(b"intro\n")
    (out / "notes.txt").write_bytes(b"notes\n")
    return out


def visible(out: Path) -> dict:
    return {k: v for k, v in snapshot(out).items() if not k.startswith(".")}




def outside(tmp_path: Path, out: Path) -> dict:
    return {k: v for k, v in snapshot(tmp_path).items()
            if not (tmp_path / k).is_relative_to(out)}


def write_set(out, files: dict, summary=None, **kw) -> OutputSet:
    with OutputSet(out, **kw) as s:
        for n, data in files.items():
            (s.stage / n).write_bytes(data)
        s.commit(summary=summary)
    return s


# -- commands ---------------------------------------------------------------------------------
def test_reproduce_never_globs_the_keys_of_a_summary(tmp_path, capsys):
    """A summary.json whose experiment key is "*" deleted the thesis: now it is a file the
    user owns, so reproduce refuses before running anything, and nothing is touched."""
    out = user_folder(tmp_path)
    (out / "summary.json").write_text(json.dumps({"experiments": {"*": {
        "runs": ["my_thesis.tex"], "figures": {"x": ["notes.txt", "../../etc"]}}}}))
    before, around = snapshot(out), outside(tmp_path, out)
    one_line_exit_2(capsys, ["reproduce", "--quick", "--only", "fig4a", "--out", str(out)],
                    "summary.json, which passivearm did not write")
    assert snapshot(out) == before and outside(tmp_path, out) == around


def test_simulate_keeps_the_files_a_foreign_summary_lists(tmp_path, capsys):
    out = user_folder(tmp_path)
    (out / "summary.json").write_text(json.dumps({"files": ["my_thesis.tex", "notes.txt",
                                                            "chapters", "summary.json"]}))
    scn = tmp_path / "s.toml"
    scn.write_text(SCENARIO.format(name="s"))
    before, around = snapshot(out), outside(tmp_path, out)
    one_line_exit_2(capsys, ["simulate", str(scn), "--out", str(out)],
                    "holds summary.json, which passivearm did not write")
    assert snapshot(out) == before and outside(tmp_path, out) == around


def test_simulate_writes_beside_the_users_files_and_reruns_replace_only_its_own(tmp_path,
                                                                                capsys):
    out = user_folder(tmp_path)
    scn = tmp_path / "s.toml"
    scn.write_text(SCENARIO.format(name="first"))
    mine = visible(out)
    assert main(["simulate", str(scn), "--out", str(out)]) in (0, 1)
    first = json.loads((out / MANIFEST).read_text())
    assert first["format"] == FORMAT and "first.csv" in first["files"]
    for n, e in first["entries"].items():  # every file named with its size and hash
        assert fingerprint(out / n) == (e["size"], e["sha256"], e["ino"])
    scn.write_text(SCENARIO.format(name="second"))
    assert main(["simulate", str(scn), "--out", str(out)]) in (0, 1)
    capsys.readouterr()
    now = visible(out)
    assert not (out / "first.csv").exists() and (out / "second.csv").is_file()
    assert {k: now[k] for k in mine} == mine  # the user's files, byte for byte


def test_export_c_never_removes_a_tree_a_foreign_manifest_lists(tmp_path, capsys):
    out = user_folder(tmp_path)
    (out / "manifest.json").write_text(json.dumps({"files": ["chapters", "my_thesis.tex",
                                                             "notes.txt", "manifest.json"]}))
    before, around = snapshot(out), outside(tmp_path, out)
    one_line_exit_2(capsys, ["export-c", "--arm", "paper", "--controlled", "y", "--target",
                             "0.05", "--out", str(out)], "holds other files")
    assert snapshot(out) == before and outside(tmp_path, out) == around


def test_export_c_replaces_only_its_own_previous_export(tmp_path, capsys):
    pytest.importorskip("casadi")
    from passivearm.codegen import export_c
    from passivearm.control import CouplingController, Step
    from passivearm.model.planar import paper_arm

    ctrl = CouplingController(paper_arm(torque_limit=40.0), ["y"], reference=Step([0.05]))
    out = export_c(ctrl, tmp_path / "c", compile_check=False)
    assert (out / "manifest.json").is_file() and (out / "pa_f32.c").is_file()
    export_c(ctrl, out, precision="double", compile_check=False)  # a previous export: replaced
    assert not (out / "pa_f32.c").exists() and (out / "pa.c").is_file()
    # the user edits one exported file: it is no longer passivearm's, the export refuses
    (out / "pa.c").write_bytes(b"/* my tuned controller */\n")
    with pytest.raises(OutputError, match="holds other files"):
        export_c(ctrl, out, precision="double", compile_check=False)
    assert (out / "pa.c").read_bytes() == b"/* my tuned controller */\n"


def test_identify_refuses_a_foreign_arm_file_before_the_work(tmp_path, capsys):
    out = user_folder(tmp_path)
    (out / "arm.toml").write_bytes(b"# my hand-tuned arm\n")
    data = tmp_path / "data.csv"
    data.write_text("t,q1\n0,0\n")  # never read: the folder is refused first
    before = snapshot(out)
    one_line_exit_2(capsys, ["identify", str(data), "--arm", "paper", "--out", str(out)],
                    "holds arm.toml, which passivearm did not write")
    assert snapshot(out) == before


# -- the output set itself --------------------------------------------------------------------
def test_a_planted_pending_manifest_gets_nothing_deleted(tmp_path, capsys):
    out = user_folder(tmp_path)
    before = visible(out)
    # the old format (names only): not a manifest passivearm can verify -> refused, kept
    (out / PENDING).write_text(json.dumps({"files": ["my_thesis.tex", "notes.txt"]}))
    with pytest.raises(OutputError, match="not a manifest this passivearm wrote"):
        write_set(out, {"run.csv": b"1\n"})
    assert visible(out) == before
    # the current format with made-up hashes: the files do not match, so they stay (a note)
    fake = {"size": len(THESIS), "sha256": "0" * 64, "ino": 1}
    (out / PENDING).write_text(json.dumps({"format": FORMAT, "files": [], "entries": {
        "my_thesis.tex": fake, "notes.txt": fake, "../outside.txt": fake, "*": fake}}))
    s = write_set(out, {"run.csv": b"1\n"})
    assert {k: v for k, v in visible(out).items() if k != "run.csv"} == before
    assert any("my_thesis.tex" in n and "not the file passivearm" in n for n in s.notes)
    assert "my_thesis.tex" in capsys.readouterr().err
    assert not (out / PENDING).exists()


def test_a_foreign_file_under_an_output_name_is_refused_before_and_at_commit(tmp_path):
    out = user_folder(tmp_path)
    (out / "summary.json").write_bytes(b'{"mine": true}\n')
    with pytest.raises(OutputError, match="holds summary.json"):
        OutputSet(out, expect=["summary.json"])
    s = OutputSet(out)  # not announced: found at commit, before anything changed
    (s.stage / "summary.json").write_bytes(b"{}")
    (s.stage / "run.csv").write_bytes(b"1")
    with pytest.raises(OutputError, match="holds summary.json"):
        s.commit(summary="summary.json")
    assert (out / "summary.json").read_bytes() == b'{"mine": true}\n'
    assert not (out / "run.csv").exists() and not (out / MANIFEST).exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".passivearm-stage-")]


def test_a_file_the_user_edited_is_kept_and_named(tmp_path, capsys):
    out = tmp_path / "o"
    write_set(out, {"a.csv": b"a", "b.csv": b"b"})
    (out / "a.csv").write_bytes(b"edited by hand")
    s = write_set(out, {"c.csv": b"c"})
    assert (out / "a.csv").read_bytes() == b"edited by hand"
    assert not (out / "b.csv").exists()  # unchanged, provably passivearm's: removed
    assert s.notes and str(out / "a.csv") in s.notes[0]
    assert f"kept {out / 'a.csv'}" in capsys.readouterr().err
    assert json.loads((out / MANIFEST).read_text())["files"] == ["c.csv"]
    # the next set writing a.csv again refuses: it is the user's now
    with pytest.raises(OutputError, match="holds a.csv"):
        write_set(out, {"a.csv": b"new"})
    assert (out / "a.csv").read_bytes() == b"edited by hand"


def test_a_forged_manifest_with_other_hashes_deletes_nothing(tmp_path):
    out = user_folder(tmp_path)
    before = visible(out)
    (out / MANIFEST).write_text(json.dumps({"format": FORMAT, "files": ["my_thesis.tex"],
                                            "entries": {"my_thesis.tex": {
                                                "size": 1, "sha256": "a" * 64},
                                                "chapters": {"size": 0, "sha256": "b" * 64}}}))
    write_set(out, {"run.csv": b"1"})
    assert {k: v for k, v in visible(out).items() if k != "run.csv"} == before
    # a file that is not regular (a link to the thesis) is never passivearm's either
    (out / "link.tex").symlink_to(out / "my_thesis.tex")
    (out / MANIFEST).write_text(json.dumps({"format": FORMAT, "files": [], "entries": {
        "link.tex": {"size": len(THESIS), "sha256": file_digest(out / "my_thesis.tex")[1]}}}))
    write_set(out, {"run2.csv": b"2"})
    assert (out / "link.tex").is_symlink() and (out / "my_thesis.tex").read_bytes() == THESIS


def test_a_manifest_with_the_right_hashes_of_other_files_proves_nothing(tmp_path):
    """The hashes of the user's own files (anyone holding them can compute these), or a
    manifest copied from a folder where passivearm wrote files with the same content: the
    inode numbers differ, so the files are not passivearm's and stay."""
    out = user_folder(tmp_path)
    size, digest, ino = fingerprint(out / "my_thesis.tex")
    (out / MANIFEST).write_text(json.dumps({"format": FORMAT, "files": ["my_thesis.tex"],
                                            "entries": {"my_thesis.tex": {
                                                "size": size, "sha256": digest,
                                                "ino": ino + 1}}}))
    write_set(out, {"run.csv": b"1"})
    assert (out / "my_thesis.tex").read_bytes() == THESIS
    other = tmp_path / "other"
    write_set(other, {"my_thesis.tex": THESIS, "notes.txt": b"notes\n"})
    shutil.copyfile(other / MANIFEST, out / MANIFEST)
    before = visible(out)
    write_set(out, {"run2.csv": b"2"})
    assert {k: v for k, v in visible(out).items() if k != "run2.csv"} == before


def test_hidden_parts_and_stages_it_did_not_create_stay(tmp_path):
    out = user_folder(tmp_path)
    part = out / ".my_thesis.tex.999999999.abcdefgh.part"  # the pattern of atomic_write
    part.write_bytes(b"autosave of the thesis")
    old_part = out / ".draft.part"
    old_part.write_bytes(b"an editor's part file")
    stage = out / ".passivearm-stage-999999999-abc"
    stage.mkdir()
    (stage / "thesis-backup.tex").write_bytes(THESIS)
    forged = out / ".passivearm-stage-999999998-def"  # a marker copied from elsewhere
    forged.mkdir()
    (forged / "keep.txt").write_bytes(b"keep")
    (forged / STAGE_MARK).write_text(json.dumps({"name": forged.name, "pid": 999999998,
                                                 "dev": 1, "ino": 2, "token": "x"}))
    before = snapshot(out)
    write_set(out, {"run.csv": b"1"})
    after = snapshot(out)
    assert {k: after.get(k) for k in before} == before


def test_a_killed_runs_own_stage_is_removed(tmp_path):
    """The marker proves a stage this module made in a process that no longer runs."""
    out = tmp_path / "o"
    code = ("import os, sys; sys.path.insert(0, sys.argv[2]);"
            "from passivearm.outdir import OutputSet;"
            "s = OutputSet(sys.argv[1]); (s.stage / 'x.csv').write_text('x');"
            "os.kill(os.getpid(), 9)")
    src = str(Path(__file__).resolve().parents[1] / "src")
    subprocess.run([sys.executable, "-c", code, str(out), src], check=False)
    stages = [p for p in out.iterdir() if p.name.startswith(".passivearm-stage-")]
    assert len(stages) == 1 and (stages[0] / STAGE_MARK).is_file()
    write_set(out, {"y.csv": b"y"})
    assert not stages[0].exists()


def test_a_symlinked_lock_creates_nothing_outside(tmp_path):
    out = user_folder(tmp_path)
    target = tmp_path / "elsewhere" / "created-by-passivearm"
    target.parent.mkdir()
    (out / LOCK).symlink_to(target)
    before, around = snapshot(out), outside(tmp_path, out)
    with pytest.raises(OutputError, match="symbolic link"):
        write_set(out, {"run.csv": b"1"})
    assert not target.exists()
    assert snapshot(out) == before and outside(tmp_path, out) == around
    # a FIFO under the lock's name: refused too, never blocks
    (out / LOCK).unlink()
    os.mkfifo(out / LOCK)
    with pytest.raises(OutputError, match="not a regular file"):
        write_set(out, {"run.csv": b"1"})


def test_an_aborted_set_into_a_new_folder_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt), OutputSet(tmp_path / "new") as s:
        (s.stage / "x.csv").write_bytes(b"x")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
