"""A robustness chunk is used only if it is the chunk asked for (issue 24, deliverable 3): its
embedded configuration equals the sweep's, its arrays have the chunk's length and dtypes, its
verdicts agree with its errors. A chunk from another configuration, one with arrays cut short,
one with ``success`` stored as the text 'False', one that counts a miss as a pass: each is
recomputed with a one-line note, and the sweep's numbers equal a clean run's. A store folder
others can write is refused in one line."""

from __future__ import annotations

import math
import os
import shutil

import numpy as np
import pytest

from passivearm.cli import main
from passivearm.outdir import UnsafeDirectoryError
from passivearm.robustness import SweepSpec, run_sweep
from passivearm.robustness.run import plan_chunks
from passivearm.robustness.store import ChunkStore


def spec(size=2.0):
    return SweepSpec.build(["coupling_y"], ["torque_noise"], samples=3, chunk_size=3,
                           sizes={"torque_noise": [size]}, workspace=0)


def rows(res):
    return [(r["sample"], r["success"], r["error"], r["status"]) for r in res.rows]


def same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert all(u == v or (isinstance(u, float) and math.isnan(u) and math.isnan(v))
                   for u, v in zip(x, y, strict=True)), (x, y)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean")
    return out, run_sweep(spec(), out=out, workers=0, progress=False, report=False)


def forge(path, **changes):
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    data.update(changes)
    with open(path, "wb") as f:
        np.savez(f, **data)


def rerun(tmp_path, clean, edit, capfd):
    """Copy the clean store, apply ``edit(store, chunk)`` to the perturbed cell's chunk,
    run the sweep again: (result, notes on stderr)."""
    src, ref = clean
    out = tmp_path / "run"
    shutil.copytree(src / "chunks", out / "chunks")
    chunk = next(c for c in plan_chunks(spec()) if c.perturbation == "torque_noise")
    store = ChunkStore(out)
    edit(store, chunk)
    capfd.readouterr()
    res = run_sweep(spec(), out=out, workers=0, progress=False, report=False)
    err = capfd.readouterr().err
    same(rows(res), rows(ref))
    assert res.computed == 1 and res.stored == len(plan_chunks(spec())) - 1
    assert f"chunk {chunk.key}" in err and "recomputing it" in err
    return res, err


def test_the_clean_store_is_used_as_is(tmp_path, clean, capfd):
    _, res = clean
    assert len(res.rows) == sum(len(c) for c in plan_chunks(spec()))
    again = run_sweep(spec(), out=clean[0], workers=0, progress=False, report=False)
    assert again.computed == 0 and "recomputing" not in capfd.readouterr().err
    same(rows(again), rows(res))


def test_a_chunk_of_another_configuration_is_recomputed(tmp_path, clean, capfd):
    other = tmp_path / "other"
    run_sweep(spec(size=0.5), out=other, workers=0, progress=False, report=False)
    theirs = next(c for c in plan_chunks(spec(0.5)) if c.perturbation == "torque_noise")

    def swap(store, chunk):
        shutil.copyfile(ChunkStore(other).path(theirs.key), store.path(chunk.key))

    _, err = rerun(tmp_path, clean, swap, capfd)
    assert "hash to its name" in err


def test_a_chunk_with_arrays_cut_short_is_recomputed(tmp_path, clean, capfd):
    def cut(store, chunk):
        with np.load(store.path(chunk.key)) as z:
            short = {f: z[f][:1] for f in ("sample", "success", "error", "peak_torque",
                                           "status", "time", "compiled")}
        forge(store.path(chunk.key), **short)

    _, err = rerun(tmp_path, clean, cut, capfd)
    assert "2 rollouts missing" in err


def test_success_stored_as_text_is_recomputed(tmp_path, clean, capfd):
    def text(store, chunk):
        forge(store.path(chunk.key), success=np.array(["False"] * len(chunk)),
              error=np.full(len(chunk), 5.0))

    res, err = rerun(tmp_path, clean, text, capfd)
    assert "success is stored as <U5" in err
    assert all(r["error"] < 5.0 for r in res.rows)


def test_a_miss_counted_as_a_pass_is_recomputed(tmp_path, clean, capfd):
    def lie(store, chunk):
        forge(store.path(chunk.key), success=np.ones(len(chunk), bool),
              error=np.full(len(chunk), 5.0))

    _, err = rerun(tmp_path, clean, lie, capfd)
    assert "counts as passed" in err


def test_a_store_others_can_write_is_refused(tmp_path, capsys):
    out = tmp_path / "r"
    (out / "chunks").mkdir(parents=True)
    os.chmod(out / "chunks", 0o777)
    with pytest.raises(UnsafeDirectoryError, match="writable by group or others"):
        ChunkStore(out).save("k", {}, {})
    rc = main(["robustness", "--workers", "0", "--controllers", "coupling_y",
               "--perturbations", "torque_noise", "--size", "torque_noise=2.0", "--samples",
               "1", "--workspace", "0", "--no-progress", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and "chunk store" in err, err
    fresh = tmp_path / "fresh"
    run_sweep(spec(), out=fresh, workers=0, progress=False, report=False)
    assert (os.stat(fresh / "chunks").st_mode & 0o777) == 0o700
