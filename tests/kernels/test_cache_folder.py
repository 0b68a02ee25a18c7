"""The numba cache (kernels/cache.py): one cache for every copy of the package whatever its
path (pip install . and pip install -e . share it), and a cache folder that is the user's own
(created 0700; an existing one given by PASSIVEARM_NUMBA_CACHE or NUMBA_CACHE_DIR refused,
with one line, when others could write it: numba's index files are pickles)."""

import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from passivearm.kernels import cache

SRC = Path(cache.__file__).resolve().parents[1]  # the passivearm package

#: run in a subprocess: compile (or load) one small kernel, say where and what compiled
PROBE = """
import json, sys
import numpy as np
from passivearm.kernels import cache, limits
import passivearm
limits.clip_torque(np.ones(2), np.ones(2), np.arange(2), np.empty(2))
print(json.dumps({"package": passivearm.__file__, "cache": cache.CACHE_DIR,
                  "refused": cache.CACHE_REFUSED,
                  "compiled": cache.COMPILE_NOTICE.compiled}))
"""


def probe(pythonpath, **env_vars):
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "PASSIVEARM_NUMBA_CACHE")}
    env.update(PYTHONPATH=str(pythonpath), PASSIVEARM_COMPILE_NOTICE="1", **env_vars)
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1]), done.stderr


def copy_package(dest: Path) -> Path:
    shutil.copytree(SRC, dest / "passivearm", ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def test_two_copies_of_the_package_at_different_paths_share_one_cache(tmp_path):
    a = copy_package(tmp_path / "site-packages")
    b = copy_package(tmp_path / "checkout" / "src")
    shared = tmp_path / "new" / "numba"
    first, err = probe(a, PASSIVEARM_NUMBA_CACHE=str(shared))
    assert first["package"].startswith(str(a)) and first["refused"] is None
    for folder in (tmp_path / "new", shared, Path(first["cache"])):  # created private
        assert stat.S_IMODE(folder.stat().st_mode) == 0o700, folder
    assert first["compiled"] == ["limits.clip_torque"], err  # an empty cache compiles
    second, err = probe(b, PASSIVEARM_NUMBA_CACHE=str(shared))
    assert second["package"].startswith(str(b))
    assert second["cache"] == first["cache"]
    assert second["compiled"] == [] and "compiling" not in err, err  # loaded, not compiled
    # one set of files, under the package's own folder names (no path hash)
    files = sorted(p.relative_to(first["cache"]).as_posix()
                   for p in Path(first["cache"]).rglob("*.nbi"))
    assert files == [f for f in files if f.startswith("kernels/")] and len(files) == 1


def test_an_edited_kernel_source_is_not_loaded_from_the_cache_of_the_old_one(tmp_path):
    a = copy_package(tmp_path / "a")
    shared = tmp_path / "numba"
    probe(a, PASSIVEARM_NUMBA_CACHE=str(shared))
    limits = a / "passivearm" / "kernels" / "limits.py"
    limits.write_text(limits.read_text() + "\n# edited\n")
    again, _ = probe(a, PASSIVEARM_NUMBA_CACHE=str(shared))
    assert again["compiled"] == ["limits.clip_torque"]


@pytest.mark.parametrize("variable", ["PASSIVEARM_NUMBA_CACHE", "NUMBA_CACHE_DIR"])
def test_a_cache_folder_others_can_write_is_refused_in_one_line(tmp_path, variable):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    planted = shared / "planted.nbi"
    planted.write_bytes(b"not a pickle of ours")
    out, err = probe(SRC.parent, **{variable: str(shared)})
    lines = [ln for ln in err.splitlines() if "refusing" in ln]
    assert len(lines) == 1 and str(shared) in lines[0] and "writable by group or others" in \
        lines[0] and variable in lines[0], err
    assert out["refused"] and not out["cache"].startswith(str(shared))
    assert Path(out["cache"]).name.startswith("passivearm-numba-")  # a private mkdtemp
    assert not Path(out["cache"]).exists()  # removed when the process ended
    assert out["compiled"] == ["limits.clip_torque"]  # compiled privately, nothing loaded
    assert sorted(p.name for p in shared.iterdir()) == ["planted.nbi"]  # nothing written


def test_folder_problem_names_another_owner_and_group_write(tmp_path, monkeypatch):
    d = tmp_path / "d"
    d.mkdir(mode=0o700)
    assert cache.folder_problem(str(d)) is None
    assert cache.folder_problem(str(tmp_path / "absent")) is None
    uid = d.stat().st_uid
    monkeypatch.setattr(os, "getuid", lambda: uid + 1)
    assert "is owned by user id" in cache.folder_problem(str(d))
    monkeypatch.undo()
    d.chmod(0o770)
    assert "mode 0770" in cache.folder_problem(str(d))
    f = tmp_path / "f"
    f.write_text("")
    assert cache.folder_problem(str(f)) == "is not a folder"
