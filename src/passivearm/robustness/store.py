"""On-disk store of finished chunks: ``DIR/chunks/<key>.npz``, one file per chunk.

The key is the hash of the chunk's configuration and the package version
(:attr:`passivearm.robustness.chunks.ChunkSpec.key`), so a rerun with the same configuration
finds every chunk and recomputes nothing, and a changed configuration or version never reads
an old one. A chunk is written to a temporary file in the same folder and renamed onto its
name (:func:`passivearm.sim.result.atomic_write`): a file under a chunk's name is always
complete. A file that still fails to load (a disk error) is treated as missing, recomputed,
and replaced.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from passivearm._files import loads_json, open_npz
from passivearm.robustness.chunks import FIELDS
from passivearm.sim.result import atomic_write


class ChunkStore:
    """Chunks of a sweep under ``root/chunks`` (module doc)."""

    def __init__(self, root):
        self.root = Path(root)
        self.dir = self.root / "chunks"

    def path(self, key: str) -> Path:
        return self.dir / f"{key}.npz"

    def load(self, key: str) -> dict | None:
        """The chunk's arrays ({field: array}), ``config`` (dict) and ``cpu_s`` (the CPU
        seconds it took, NaN if not recorded), or None if absent or unreadable."""
        p = self.path(key)
        if not p.is_file():
            return None
        try:  # bounded (passivearm._files.open_npz): a regular file, its members unpacked
            with open_npz(p, "robustness chunk") as fh, np.load(fh, allow_pickle=False) as z:
                out = {f: z[f] for f in FIELDS}
                out["config"] = loads_json(str(z["config"]), f"{p} (its config)")
                out["cpu_s"] = z["cpu_s"] if "cpu_s" in z.files else np.array(np.nan)
        except (OSError, ValueError, KeyError, EOFError, MemoryError, zipfile.BadZipFile):
            return None  # ConfigError (a ValueError) included: recomputed
        return out

    def save(self, key: str, arrays: dict, config: dict) -> Path:
        """Write the chunk atomically (temporary file + rename)."""
        payload = {f: np.asarray(arrays[f]) for f in FIELDS}
        payload["cpu_s"] = np.asarray(arrays.get("cpu_s", np.nan), float)
        payload["config"] = np.array(json.dumps(config, sort_keys=True, default=float))
        p = self.path(key)
        atomic_write(p, lambda f: np.savez(f, **payload), mode="wb")
        return p

    def keys(self) -> set[str]:
        """Keys of the chunk files present (temporary files excluded)."""
        if not self.dir.is_dir():
            return set()
        return {p.stem for p in self.dir.glob("*.npz") if not p.name.startswith(".")}


__all__ = ["ChunkStore"]
