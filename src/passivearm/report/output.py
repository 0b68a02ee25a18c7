"""Writing an experiment's outputs: figures (PNG + SVG), run data (CSV), maps (CSV + NPZ) and
``summary.json``. Every file goes through :func:`passivearm.sim.result.atomic_write`, so an
interrupted run never leaves a half-written file under its final name.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from passivearm.experiments.metrics import METRIC_UNITS
from passivearm.safetext import file_name
from passivearm.sim.result import atomic_write, json_data

#: figure metadata without the creation date, so that a rerun writes the same bytes
_METADATA = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None}}


def save_figure(fig, out_dir, name: str) -> list[Path]:
    """Save ``fig`` as ``name.png`` (at matplotlib's ``savefig.dpi``, by default the figure's
    own, 100 dpi) and ``name.svg`` in ``out_dir``; closes it if pyplot manages it.

    The figure's layout engine (constrained layout) runs once, at the PNG's resolution, and
    is then frozen: both files draw the figure once each, from the same layout.
    ``Figure.savefig`` would otherwise draw the figure a third time, without rendering, only
    to run the layout (about a fifth of a report figure's time).

    Returns the two paths.
    """
    import sys

    import matplotlib
    from matplotlib.backend_bases import FigureCanvasBase
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    out_dir = Path(out_dir)
    if type(fig.canvas) is FigureCanvasBase:
        # a figure no backend manages (report/canvas.py) draws on an Agg canvas of its own:
        # the layout and the PNG then share one renderer and its text-metrics cache
        FigureCanvasAgg(fig)
    engine = fig.get_layout_engine()
    if engine is not None:
        # the layout as savefig computes it: at the resolution of the PNG
        dpi = matplotlib.rcParams["savefig.dpi"]
        dpi = fig.dpi if dpi == "figure" else dpi
        own_dpi, manager = fig.dpi, fig.canvas.manager
        fig.canvas.manager = None  # as savefig: a window showing the figure is not resized
        fig.dpi = dpi
        try:
            engine.execute(fig)
        except ValueError:  # as Figure.draw: a figure too small for its margins keeps them
            pass
        finally:
            fig.dpi = own_dpi
            fig.canvas.manager = manager
        # no engine at all: with the placeholder of set_layout_engine("none"), savefig would
        # still draw the figure once without rendering before each file
        with matplotlib.rc_context({"figure.autolayout": False,
                                    "figure.constrained_layout.use": False}):
            fig.set_layout_engine(None)
    paths = []
    for fmt in ("png", "svg"):
        buf = io.BytesIO()
        # reproducible bytes: no date, fixed ids in the SVG (svg.hashsalt)
        with matplotlib.rc_context({"svg.hashsalt": "passivearm"}):
            fig.savefig(buf, format=fmt, metadata=_METADATA[fmt])
        path = out_dir / f"{name}.{fmt}"
        atomic_write(path, lambda f, b=buf: f.write(b.getvalue()), mode="wb")
        paths.append(Path(path))
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:  # a figure made with pyplot: release it (no-op for Figure objects)
        plt.close(fig)
    return paths


def _map_table(m) -> tuple[str, np.ndarray]:
    X, Y = np.meshgrid(m["xs"], m["ys"])
    cols = [X.ravel(), Y.ravel(), m["measure"].ravel(), m["residual"].ravel(),
            m["phi"].ravel(), m["psi"].ravel()]
    head = "x [m],y [m],measure [1],closed_form_residual [1],phi [rad],psi [rad]"
    return head, np.column_stack(cols)


def write_experiment(result, out_dir, *, viewers: bool = True) -> list[Path]:
    """Write every output of one :class:`~passivearm.experiments.ExperimentResult`.

    - each run: ``<name>_<run>.csv`` (:meth:`~passivearm.sim.SimResult.to_csv`) and, unless
      ``viewers`` is False, its interactive viewer ``<name>_<run>_viewer.html``
      (:func:`passivearm.viewer.html.write_viewer`); the experiment's run
      ``data["animate_run"]`` (default its first) is also animated as a small
      ``<name>_animation.gif`` (:func:`passivearm.report.animate.
      animate`). Their paths go to ``result.data["viewers"]`` (run -> path) and
      ``result.data["animation"]``; a run that cannot be drawn gets a note instead;
    - each singularity map (``data["maps"]``): ``<name>_<controlled>_<branch>.csv`` (long
      table: x, y, measure, residual, phi, psi) and all maps in ``<name>_maps.npz``;
    - each figure of :func:`passivearm.report.figures.figures_for`: ``<fig>.png`` and
      ``<fig>.svg``; their paths are stored in ``result.figures``.

    Returns every path written.
    """
    from passivearm.report.figures import figures_for

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for run, sim in result.runs.items():
        written.append(Path(sim.to_csv(out_dir / f"{result.name}_{run}.csv")))
    if viewers and result.runs:
        written += _write_viewers(result, out_dir)
    maps = result.data.get("maps") or []
    if maps:
        arrays = {}
        for m in maps:
            tag = f"{m['controlled']}_{'psi_pos' if m['branch'] > 0 else 'psi_neg'}"
            head, table = _map_table(m)

            def write(f, head=head, table=table):
                f.write(head + "\n")
                np.savetxt(f, table, delimiter=",", fmt="%.10g")

            path = out_dir / file_name(f"{result.name}_{tag}.csv")
            atomic_write(path, write)
            written.append(Path(path))
            for key in ("measure", "residual", "phi", "psi"):
                arrays[f"{tag}_{key}"] = m[key]
        arrays["xs"], arrays["ys"] = maps[0]["xs"], maps[0]["ys"]
        path = out_dir / f"{result.name}_maps.npz"
        atomic_write(path, lambda f: np.savez(f, **arrays), mode="wb")
        written.append(Path(path))
    result.figures = {}
    for fig_name, fig in figures_for(result):
        paths = save_figure(fig, out_dir, fig_name)
        result.figures[fig_name] = paths
        written.extend(paths)
    return written


#: the report's inline animation: small, short, a few frames per second
REPORT_GIF: dict[str, Any] = {"fps": 8.0, "size": (432, 324), "dpi": 72, "max_frames": 48}


def _write_viewers(result, out_dir) -> list[Path]:
    """The runs' viewers and the experiment's animation (:func:`write_experiment`)."""
    from passivearm.errors import MissingDependencyError, PassiveArmError
    from passivearm.report.animate import animate
    from passivearm.viewer.html import write_viewer

    written = []
    result.data["viewers"] = {}
    for run, sim in result.runs.items():
        try:
            path = write_viewer(sim, out_dir / f"{result.name}_{run}_viewer.html",
                                title=f"{result.name}, run {run}")
        except PassiveArmError as e:
            result.notes.append(f"No viewer for run {run}: {e}")
            continue
        result.data["viewers"][run] = path
        written.append(path)
    run = result.data.get("animate_run")
    run = run if run in result.runs else next(iter(result.runs))
    sim = result.runs[run]
    try:
        path = animate(sim, out_dir / f"{result.name}_animation.gif",
                       title=f"{result.name}, run {run}", **REPORT_GIF)
    except MissingDependencyError as e:  # said in the report and on the terminal
        from passivearm.kernels.cache import notice

        result.notes.append(f"No animation for run {run}: {e}")
        notice(f"{result.name}: no animation in the report: {e}")
        return written
    except PassiveArmError as e:
        result.notes.append(f"No animation for run {run}: {e}")
        return written
    result.data["animation"] = {"run": run, "path": path}
    written.append(path)
    return written


def _strict(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x.name if isinstance(x, Path) else x


def jsonable(x):
    """``x`` with numpy types converted, NaN/inf replaced by None (strict JSON) and paths by
    their file names (:func:`passivearm.sim.result.json_data` with that rule)."""
    return json_data(x, _strict)


def summary_dict(results, *, meta: dict) -> dict:
    """The content of ``summary.json``: ``meta`` plus, per experiment, its caption,
    parameters, metrics (SI units, see ``units``), what the paper reports, notes and files."""
    return jsonable({
        **meta,
        "units": METRIC_UNITS,
        "experiments": {r.name: {
            "caption": r.caption, "kind": r.kind, "params": r.params, "metrics": r.metrics,
            "paper": r.paper, "notes": r.notes,
            "runs": [f"{r.name}_{run}.csv" for run in r.runs],
            "figures": {k: [p.name for p in v] for k, v in r.figures.items()},
            "elapsed_s": r.data.get("elapsed_s"),
        } for r in results},
    })


def write_summary(results, out_dir, *, meta: dict) -> Path:
    """Write ``summary.json`` (:func:`summary_dict`) atomically; returns its path."""
    path = Path(out_dir) / "summary.json"
    text = json.dumps(summary_dict(results, meta=meta), indent=2, allow_nan=False)
    atomic_write(path, lambda f: f.write(text + "\n"))
    return Path(path)
