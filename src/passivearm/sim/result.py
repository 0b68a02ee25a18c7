"""The one result type of every time response: :class:`SimResult`, saved to CSV and NPZ.

Samples are taken at the control instants t_k = k dt_control (and the final time): the state
the controller saw, the torque it commanded (held over [t_k, t_k+1)), the brake states, the
singularity measure, and the operational coordinates.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from passivearm.errors import ConfigError, UnknownNameError


def atomic_write(path, write, mode: str = "w"):
    """Write a file through ``write(fileobj)`` into a temporary file, then rename it onto
    ``path``: an interrupted write never leaves a half-written file under the final name."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # the pid in the name lets a later run remove the parts of a killed one
    # (passivearm.outdir.clean_stale)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}.",
                               suffix=".part")
    try:
        with os.fdopen(fd, mode) as f:
            write(f)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def coordinate_unit(name: str) -> str:
    """'m' for position components (x, y, z, r and frame.x/y/z), 'rad' otherwise."""
    last = name.rsplit(".", 1)[-1]
    return "m" if last in ("x", "y", "z", "r") else "rad"


@dataclass
class SimResult:
    """A simulated (or measured) run.

    Attributes
    ----------
    t : (N,) s.  q, qd : (N, n) rad, rad/s.  tau : (N, r) N m, motor torques.
    locked : (N, n) bool, brake states.  measure : (N,) singularity measure (NaN where the
    controller gives none).  p : (N, k) operational coordinates named ``coord_names``.
    ref : (N, r) reference of the controlled coordinates (NaN where none).
    joint_names, coord_names, controlled : names.  meta : the configuration that made it.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    locked: np.ndarray
    measure: np.ndarray
    p: np.ndarray
    ref: np.ndarray
    joint_names: tuple[str, ...]
    coord_names: tuple[str, ...]
    controlled: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict)

    def coord(self, name: str) -> np.ndarray:
        """The logged coordinate ``name``, shape (N,)."""
        try:
            return self.p[:, self.coord_names.index(name)]
        except ValueError:
            raise UnknownNameError(f"coordinate {name!r} was not logged; logged: "
                                   f"{list(self.coord_names)}") from None

    def columns(self) -> tuple[list[str], np.ndarray]:
        """(header with units, table (N, columns)) as written to CSV."""
        head = ["t [s]"]
        cols = [self.t[:, None]]
        head += [f"{j} [rad]" for j in self.joint_names]
        cols.append(self.q)
        head += [f"{j}_dot [rad/s]" for j in self.joint_names]
        cols.append(self.qd)
        head += [f"tau_{i} [N m]" for i in range(self.tau.shape[1])]
        cols.append(self.tau)
        head += [f"{c} [{coordinate_unit(c)}]" for c in self.coord_names]
        cols.append(self.p)
        head += [f"{c}_ref [{coordinate_unit(c)}]" for c in self.controlled]
        cols.append(self.ref)
        head += [f"{j}_locked [bool]" for j in self.joint_names]
        cols.append(self.locked.astype(float))
        head += ["measure [1]"]
        cols.append(self.measure[:, None])
        return head, np.hstack(cols)

    def to_csv(self, path) -> Path:
        """Write a CSV (one header row with units, a comment row with the config)."""
        head, table = self.columns()

        def write(f):
            f.write("# " + json.dumps(_jsonable({
                "joint_names": self.joint_names, "coord_names": self.coord_names,
                "controlled": self.controlled, "meta": self.meta})) + "\n")
            f.write(",".join(head) + "\n")
            np.savetxt(f, table, delimiter=",", fmt="%.10g")

        atomic_write(path, write)
        return Path(path)

    def to_npz(self, path) -> Path:
        """Write every array and the names and config to an NPZ."""
        arrays = {k: getattr(self, k) for k in ("t", "q", "qd", "tau", "locked", "measure",
                                               "p", "ref")}
        names = {"joint_names": np.array(self.joint_names), "coord_names":
                 np.array(self.coord_names), "controlled": np.array(self.controlled, dtype=str),
                 "meta": np.array(json.dumps(_jsonable(self.meta)))}
        atomic_write(path, lambda f: np.savez(f, **arrays, **names), mode="wb")
        return Path(path)

    @classmethod
    def load(cls, path) -> SimResult:
        """Read a result written by :meth:`to_npz` or :meth:`to_csv`."""
        path = Path(path)
        if not path.exists():
            raise ConfigError(f"result file {path} does not exist")
        if path.suffix == ".npz":
            d = np.load(path, allow_pickle=False)
            return cls(**{k: d[k] for k in ("t", "q", "qd", "tau", "measure", "p", "ref")},
                       locked=d["locked"].astype(bool),
                       joint_names=tuple(d["joint_names"].tolist()),
                       coord_names=tuple(d["coord_names"].tolist()),
                       controlled=tuple(d["controlled"].tolist()),
                       meta=json.loads(str(d["meta"])))
        with open(path) as f:
            info = json.loads(f.readline()[2:])
            f.readline()
            table = np.loadtxt(f, delimiter=",", ndmin=2)
        joints, coords = tuple(info["joint_names"]), tuple(info["coord_names"])
        ctrl = tuple(info["controlled"])
        n, k, c = len(joints), len(coords), len(ctrl)
        r = table.shape[1] - (1 + 3 * n + k + c + 1)
        edges = np.cumsum([1, n, n, r, k, c, n])
        parts = np.split(table, edges, axis=1)
        return cls(t=table[:, 0], q=parts[1], qd=parts[2], tau=parts[3], p=parts[4],
                   ref=parts[5], locked=parts[6] > 0.5, measure=parts[7][:, 0],
                   joint_names=joints, coord_names=coords, controlled=ctrl,
                   meta=info["meta"])


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return str(x)
    return x
