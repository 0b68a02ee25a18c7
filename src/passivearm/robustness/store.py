"""On-disk store of finished chunks: ``DIR/chunks/<key>.npz``, one file per chunk.

The key is the hash of the chunk's configuration and the package version
(:attr:`passivearm.robustness.chunks.ChunkSpec.key`), so a rerun with the same configuration
finds every chunk and recomputes nothing, and a changed configuration or version never reads
an old one. A chunk is written to a temporary file in the same folder and renamed onto its
name (:func:`passivearm.sim.result.atomic_write`): a file under a chunk's name is always
complete.

A chunk is read back only if it is what this sweep would compute (:meth:`ChunkStore.load`):
its embedded configuration hashes to its name and equals the one asked for, and every array
of :data:`~passivearm.robustness.chunks.FIELDS` is one-dimensional with the chunk's length and
the dtype :data:`~passivearm.robustness.chunks.DTYPES` gives (``success`` a bool array, never
text), its samples are the chunk's, its status codes known, and no rollout counted as passed has
a status other than ok or an error above the tolerance. Anything else (a file from another
configuration, arrays cut short, a forged or damaged file) is treated as missing, named in a
one-line note, recomputed and replaced. The folder ``chunks`` is created 0700; an existing
one must be the user's and not writable by group or others
(:func:`passivearm.outdir.private_dir`), else the sweep stops with one line.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from passivearm._files import loads_json, open_npz
from passivearm.outdir import private_dir
from passivearm.robustness.chunks import DTYPES, FIELDS, OK, STATUS_NAMES
from passivearm.sim.result import atomic_write

#: a chunk file larger than this is not read (a chunk of 10**5 rollouts is about 6 MB)
MAX_CHUNK_BYTES = 64 << 20


def config_blob(config: dict) -> str:
    """The canonical JSON text of a chunk's configuration (what its key hashes)."""
    return json.dumps(config, sort_keys=True, default=float)


class ChunkStore:
    """Chunks of a sweep under ``root/chunks`` (module doc). ``notes`` lists the chunks
    found unusable (one line each, also printed on stderr)."""

    def __init__(self, root):
        self.root = Path(root)
        self.dir = self.root / "chunks"
        self.notes: list[str] = []
        self._checked = False

    def _ready(self) -> None:
        """The folder created 0700, or checked to be the user's alone (once)."""
        if not self._checked:
            private_dir(self.dir, "the chunk store")
            self._checked = True

    def path(self, key: str) -> Path:
        return self.dir / f"{key}.npz"

    def _note(self, key: str, why: str) -> None:
        from passivearm.kernels.cache import notice

        line = f"chunk {key} in {self.dir} not used ({why}); recomputing it"
        self.notes.append(line)
        notice(line)

    def load(self, key: str, spec=None) -> dict | None:
        """The chunk's arrays ({field: array}), ``config`` (dict) and ``cpu_s`` (the CPU
        seconds it took, NaN if not recorded), or None if absent or not usable (module doc;
        a note says why). ``spec`` (a :class:`~passivearm.robustness.chunks.ChunkSpec`):
        the chunk asked for, whose configuration and length the file must have."""
        p = self.path(key)
        if not self.dir.is_dir() or not p.exists():
            return None
        self._ready()
        if not p.is_file() or p.is_symlink():
            self._note(key, "not a regular file")
            return None
        if p.stat().st_size > MAX_CHUNK_BYTES:
            self._note(key, f"larger than {MAX_CHUNK_BYTES >> 20} MiB")
            return None
        try:  # bounded (passivearm._files.open_npz): a regular file, its members unpacked
            with open_npz(p, "robustness chunk") as fh, np.load(fh, allow_pickle=False) as z:
                out = {f: z[f] for f in FIELDS}
                config = z["config"]
                cpu = z["cpu_s"] if "cpu_s" in z.files else np.array(np.nan)
        except (OSError, ValueError, KeyError, EOFError, MemoryError, zipfile.BadZipFile) as e:
            self._note(key, f"unreadable: {type(e).__name__}")
            return None
        why = self._invalid(key, out, config, spec)
        if why:
            self._note(key, why)
            return None
        out["config"] = loads_json(str(config), f"{p} (its config)")
        out["cpu_s"] = (cpu if cpu.shape == () and cpu.dtype == np.float64
                        else np.array(np.nan))
        return out

    @staticmethod
    def _invalid(key, arrays, config, spec) -> str | None:
        """Why the chunk's contents are not the chunk ``key`` (``spec``), or None."""
        if config.shape != () or config.dtype.kind != "U":
            return "its configuration is not a text"
        text = str(config)
        try:
            parsed = loads_json(text, "the chunk's configuration")
        except ValueError:
            return "its configuration is not JSON"
        if hashlib.sha256(config_blob(parsed).encode()).hexdigest()[:24] != key:
            return "its configuration does not hash to its name"
        if spec is not None and parsed != json.loads(config_blob(spec.config())):
            return "its configuration is not the one asked for"
        length = len(spec) if spec is not None else len(arrays[FIELDS[0]])
        for f in FIELDS:
            a = arrays[f]
            if a.dtype != DTYPES[f]:
                return f"{f} is stored as {a.dtype}, not {np.dtype(DTYPES[f])}"
            if a.shape != (length,):
                return (f"{f} has shape {a.shape}, not ({length},)"
                        + (f": {length - a.size} rollouts missing" if a.ndim == 1
                           and a.size < length else ""))
        lo = spec.lo if spec is not None else int(arrays["sample"][0]) if length else 0
        if not np.array_equal(arrays["sample"], np.arange(lo, lo + length)):
            return "its samples are not the chunk's"
        if not np.isin(arrays["status"], list(STATUS_NAMES)).all():
            return "it holds unknown status codes"
        if spec is not None:  # every kind's verdict: success => status ok and error <= tol
            ok = arrays["success"]
            if (ok & ~((arrays["status"] == OK) & (arrays["error"] <= spec.criteria.tol))).any():
                return "it counts as passed a rollout that failed or missed the tolerance"
        return None

    def save(self, key: str, arrays: dict, config: dict) -> Path:
        """Write the chunk atomically (temporary file + rename)."""
        self._ready()
        payload: dict[str, Any] = {f: np.asarray(arrays[f]) for f in FIELDS}
        payload["cpu_s"] = np.asarray(arrays.get("cpu_s", np.nan), float)
        payload["config"] = np.array(config_blob(config))
        p = self.path(key)
        atomic_write(p, lambda f: np.savez(f, **payload), mode="wb")
        return p

    def keys(self) -> set[str]:
        """Keys of the chunk files present (temporary files excluded)."""
        if not self.dir.is_dir():
            return set()
        return {p.stem for p in self.dir.iterdir()
                if p.suffix == ".npz" and not p.name.startswith(".")}


__all__ = ["MAX_CHUNK_BYTES", "ChunkStore", "config_blob"]
