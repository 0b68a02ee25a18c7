"""Dynamic-singularity maps (docs/method.md section 5, the paper's Fig. 7).

The measure is that of the law (:func:`passivearm.control.law.singularity_measure`),

    mu(q) = det of the row-normalised [M_p(q); J_y(q)]   in [-1, 1],

zero exactly on the dynamic singularity. It depends on q only (M and J do not depend on qd),
so a map at rest is the map. For the paper's 2-DOF arm the zero sets are the paper's closed
forms (:func:`closed_form_paper`): with c(phi, psi) the residual below,

    y controlled:  det[M_p; J_y] = +m2 L^3 c_y,  c_y = (1/2) cos psi cos(phi + psi) - (1/3) cos phi
    x controlled:  det[M_p; J_x] = -m2 L^3 c_x,  c_x = (1/2) cos psi sin(phi + psi) - (1/3) sin phi

so mu = +- c m2 L^3 / (|M_p| |J_y|): the measure is the residual times a factor of constant
sign (+ for y, - for x) that never vanishes where J_y does not.

:func:`measure_grid` maps joint space, :func:`workspace_map` the Cartesian workspace of a
2-link arm (one inverse-kinematics branch at a time; NaN outside the reachable annulus). Both
run the compiled kernels (:mod:`passivearm.kernels.batch`) on every core.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numba
import numpy as np

from passivearm.analysis.batch import _locked_mask, measure_grid_planar
from passivearm.control.fast import _coords, planar_plan
from passivearm.control.law import measure_scales, singularity_measure
from passivearm.errors import ConfigError, ModelError, NonFiniteError, UnreachableError
from passivearm.kernels.batch import _workspace_rows, workspace_map_kernel
from passivearm.kernels.scratch import ws_rows
from passivearm.safetext import csv_row
from passivearm.sim.result import atomic_write, read_npz


def measure_grid(arm, controlled, q1, q2, *, q_rest=None, locked=None,
                 parallel: bool = True, generated: bool | None = None) -> np.ndarray:
    """Singularity measure over a joint-space grid.

        out[j, i] = mu(q1[i], q2[j], *q_rest)

    Parameters
    ----------
    arm : the arm (planar arms run compiled and parallel; other arms one state at a time).
    controlled : the r controlled coordinate names, e.g. ``["y"]``.
    q1, q2 : (m1,), (m2,) angles of joints 1 and 2, rad.
    q_rest : (n - 2,) angles of the other joints, rad (default zeros).
    locked : joints held by locked brakes.  parallel : use every core.
    generated : the kernel generated from the symbolic model where it covers the arm (planar,
        2 or 3 joints, tip x/y, joint or link-angle coordinates; the default), False for the
        readable kernel (the same numbers to 1e-12).

    Returns
    -------
    (len(q2), len(q1)) array of mu (dimensionless, in [-1, 1]); rows follow q2, so
    ``pcolormesh(q1, q2, out)`` draws it.
    """
    if arm.n < 2:
        raise ModelError(f"a joint grid needs at least two joints; this arm has {arm.n}")
    return measure_grid_planar(arm, controlled, q1, q2, q_rest=q_rest, locked=locked,
                               parallel=parallel, generated=generated)


@dataclass
class SingularityMap:
    """The measure over a Cartesian grid of tip positions.

    Attributes
    ----------
    xs : (nx,) tip x, m.  ys : (ny,) tip y, m.
    measure : (ny, nx) mu at rest (NaN where the tip cannot reach).
    controlled : the controlled coordinate names.  branch : the IK branch (+1: q2 >= 0).
    arm : the arm's name.  q1, q2 : (ny, nx) joint angles of each grid point, rad (NaN
    outside).
    """

    xs: np.ndarray
    ys: np.ndarray
    measure: np.ndarray
    controlled: tuple[str, ...]
    branch: int
    arm: str
    q1: np.ndarray | None = field(default=None, repr=False)
    q2: np.ndarray | None = field(default=None, repr=False)

    def reachable(self) -> np.ndarray:
        """(ny, nx) bool: grid points inside the workspace."""
        return np.isfinite(self.measure)

    def to_npz(self, path) -> Path:
        """Write xs, ys, measure, q1, q2 and the metadata to a ``.npz`` file (atomic);
        returns the path."""
        def write(f):
            np.savez(f, xs=self.xs, ys=self.ys, measure=self.measure,
                     q1=self.q1 if self.q1 is not None else np.full(self.measure.shape, np.nan),
                     q2=self.q2 if self.q2 is not None else np.full(self.measure.shape, np.nan),
                     controlled=np.array(self.controlled), branch=self.branch,
                     arm=np.array(self.arm))

        atomic_write(path, write, "wb")
        return Path(path)

    @classmethod
    def from_npz(cls, path) -> SingularityMap:
        """Read a map written by :meth:`to_npz`."""
        d = read_npz(path, "SingularityMap.to_npz", "singularity map")
        try:
            return cls(d["xs"], d["ys"], d["measure"], tuple(str(c) for c in d["controlled"]),
                       int(d["branch"]), str(d["arm"]), d["q1"], d["q2"])
        except (KeyError, TypeError, ValueError) as e:
            raise ConfigError(f"{path} is not a complete singularity map ({e}); write it "
                              "again with SingularityMap.to_npz") from None

    def to_csv(self, path) -> Path:
        """Write one row per grid point: ``x_m,y_m,measure,q1_rad,q2_rad`` (NaN outside);
        returns the path."""
        X, Y = np.meshgrid(self.xs, self.ys)
        cols = [X.ravel(), Y.ravel(), self.measure.ravel()]
        for qq in (self.q1, self.q2):
            cols.append((qq if qq is not None else np.full(self.measure.shape, np.nan)).ravel())
        data = np.column_stack(cols)

        def write(f):
            f.write(csv_row([f"# arm={self.arm} controlled={','.join(self.controlled)} "
                             f"branch={self.branch:+d}"]))
            np.savetxt(f, data, delimiter=",", header="x_m,y_m,measure,q1_rad,q2_rad",
                       comments="", fmt="%.17g")

        atomic_write(path, write, "w")
        return Path(path)

    #: the earlier names of :meth:`to_npz` and :meth:`from_npz`
    save_npz = to_npz
    load_npz = from_npz


#: grid points from which :func:`workspace_map` runs on every core
PARALLEL_MIN_POINTS = 100_000


def workspace_map(arm, controlled, xs, ys, *, branch: int = +1, locked=None,
                  parallel: bool = True) -> SingularityMap:
    """Singularity measure over a Cartesian grid of tip positions of a 2-link arm.

        measure[j, i] = mu(q(xs[i], ys[j]; branch)),   q from ``arm.inverse_kinematics``

    at rest (the measure depends on q only).

    Parameters
    ----------
    arm : a 2-link arm with ``inverse_kinematics(x, y, branch=)`` (the planar family).
    controlled : the r controlled coordinate names, e.g. ``["y"]`` or ``["x"]``.
    xs : (nx,) m.  ys : (ny,) m.  branch : +1 (q2 >= 0) or -1 (q2 <= 0).
    parallel : use every core for grids of :data:`PARALLEL_MIN_POINTS` points or more (the
        same numbers as one core).

    Returns
    -------
    :class:`SingularityMap` with measure (ny, nx); NaN outside the workspace.
    """
    if branch not in (1, -1):
        raise ConfigError(f"branch must be +1 or -1, got {branch!r}")
    if arm.n != 2 or not hasattr(arm, "inverse_kinematics"):
        raise ModelError(f"workspace maps need a 2-link arm with closed-form inverse kinematics;"
                         f" {getattr(arm, 'name', type(arm).__name__)} has {arm.n} joints")
    xs = np.ascontiguousarray(np.asarray(xs, float).reshape(-1))
    ys = np.ascontiguousarray(np.asarray(ys, float).reshape(-1))
    if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ys))):
        raise NonFiniteError("grid coordinates xs, ys must be finite")
    coords = _coords(arm, controlled)
    lk = _locked_mask(arm, locked)
    shape = (ys.size, xs.size)
    out, q1o, q2o = np.empty(shape), np.empty(shape), np.empty(shape)
    plan = planar_plan(arm, coords)
    if plan is not None and out.size:
        # threads only for a large grid: below it (the viewer's 81 x 81, Fig. 7's maps) one
        # core takes milliseconds, less than the threads' start and the parallel kernel's
        # first compile (3 s, once per machine)
        parallel = parallel and out.size >= PARALLEL_MIN_POINTS
        nch = max(1, min(ys.size, 8 * numba.get_num_threads())) if parallel else 1
        wss = np.zeros((nch, ws_rows(plan.n, plan.r), plan.n))
        qs = np.zeros((nch, 2))
        args = (plan.P, plan.g, plan.kinds, plan.idx, plan.passive, lk, measure_scales(coords),
                xs, ys, float(branch), out, q1o, q2o)
        if parallel:
            workspace_map_kernel(*args, wss, qs)
        else:
            _workspace_rows(*args, 0, ys.size, wss[0], qs[0])
    else:
        for j in range(ys.size):
            for i in range(xs.size):
                try:
                    q = arm.inverse_kinematics(xs[i], ys[j], branch=branch)
                except UnreachableError:
                    out[j, i] = q1o[j, i] = q2o[j, i] = np.nan
                    continue
                q1o[j, i], q2o[j, i] = q
                out[j, i] = singularity_measure(arm.mass_matrix(q), coords.jacobian(q),
                                                passive=arm.actuation.passive, locked=lk,
                                                row_scale=measure_scales(coords))
    return SingularityMap(xs, ys, out, tuple(coords.names), int(branch),
                          getattr(arm, "name", type(arm).__name__), q1o, q2o)


def closed_form_paper(controlled, phi, psi):
    """The paper's closed-form dynamic-singularity residual (docs/method.md section 5).

        y controlled:  c = (1/2) cos(psi) cos(phi + psi) - (1/3) cos(phi)
        x controlled:  c = (1/2) cos(psi) sin(phi + psi) - (1/3) sin(phi)

    Zero exactly on the singular set of the paper's arm (any m1, J_M, D1). For that arm the
    measure is mu = +c (y) or -c (x) times m2 L^3 / (|M_p| |J_y|) > 0 (module doc).

    Parameters
    ----------
    controlled : ``"y"`` or ``"x"`` (or a one-element list of it).
    phi, psi : joint angles, rad (arrays broadcast).

    Returns
    -------
    c, dimensionless, the broadcast shape of phi and psi.
    """
    name = controlled if isinstance(controlled, str) else (
        controlled[0] if len(controlled) == 1 else None)
    phi = np.asarray(phi, dtype=float)
    psi = np.asarray(psi, dtype=float)
    if name == "y":
        return 0.5 * np.cos(psi) * np.cos(phi + psi) - np.cos(phi) / 3.0
    if name == "x":
        return 0.5 * np.cos(psi) * np.sin(phi + psi) - np.sin(phi) / 3.0
    raise ConfigError(f"the paper's closed form is for controlled 'x' or 'y', got "
                      f"{controlled!r}")


__all__ = ["SingularityMap", "closed_form_paper", "measure_grid", "workspace_map"]
