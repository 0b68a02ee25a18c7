"""The interactive viewer: one self-contained HTML page per run (``passivearm view``).

No server and no network: the page holds its script (``static/viewer.js``, and for spatial
arms three.js, ``static/three.min.js``), its style and the run's data inline. It shows

- the arm at the time of a slider, with play/pause and a playback speed (planar arms on a
  2-D canvas, spatial arms in WebGL with orbit controls: drag to turn, wheel to zoom);
- linked plots against time, each with a cursor at the slider's time (click a plot to seek):
  controlled coordinates with their references, compensating (logged, not controlled)
  coordinates, motor torques, the singularity measure, the brake states;
- for a 2-link planar arm, the dynamic-singularity map of the controlled coordinate
  (:func:`passivearm.analysis.singularity.workspace_map`, on the inverse-kinematics branch
  the arm is on at the slider's time) with the tip's path over it.

The arm canvas exposes what it drew for tests and tools: ``data-t`` (s), ``data-index``
(sample of the run), ``data-tip-px``/``data-tip-py`` (CSS pixels from the canvas' top-left)
and ``data-transform`` = [sx, ox, sy, oy] with px = ox + sx x, py = oy - sy y (x, y in m).
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from passivearm.errors import PassiveArmError
from passivearm.safetext import html_text, script_json
from passivearm.sim.result import atomic_write, coordinate_unit
from passivearm.viewer.drawing import RunDrawing

#: most samples a page holds (the run is thinned evenly, the last sample kept)
MAX_SAMPLES = 1500
#: grid points per side of the singularity map
MAP_GRID = 81


def _static(name: str) -> str:
    return resources.files("passivearm.viewer").joinpath("static", name).read_text()


def _round(a, digits):
    """A nested list of ``a`` rounded, NaN and inf as None (JSON null)."""
    a = np.asarray(a, float)
    out = np.round(a, digits).astype(object)
    out[~np.isfinite(a)] = None
    return out.tolist()


def _series(result, drawing: RunDrawing, arm) -> list[dict]:
    """The plot groups: (title, unit, lines) of the page's linked plots."""
    idx = drawing.index
    groups: list[dict[str, Any]] = []
    ctrl = list(result.controlled)
    cols = ("#1f4e9c", "#c0392b", "#2e8b57", "#8e44ad", "#d35400", "#555555")

    def value(name):
        if name in result.coord_names:
            return result.coord(name)[idx]
        if name in result.joint_names:
            return result.q[idx, result.joint_names.index(name)]
        try:
            cs = arm.coordinates([name])
            return np.array([cs.value(q)[0] for q in result.q[idx]])
        except PassiveArmError:
            return None

    units = list(dict.fromkeys(coordinate_unit(c) for c in ctrl))
    for unit in units:  # one plot per unit (positions in m, angles in rad)
        lines = []
        for i, c in enumerate(ctrl):
            if coordinate_unit(c) != unit:
                continue
            y = value(c)
            col = cols[i % len(cols)]
            if y is not None:
                lines.append({"name": c, "y": _round(y, 7), "color": col})
            ref = result.ref[idx, i] if result.ref.size else None
            if ref is not None and np.isfinite(ref).any():
                lines.append({"name": f"{c} ref", "y": _round(ref, 7), "color": col,
                              "dash": True})
        if lines:
            groups.append({"title": "controlled coordinates (dashed: reference)",
                           "unit": unit, "lines": lines})
    comp = [c for c in result.coord_names if c not in ctrl]
    if comp:
        groups.append({"title": "compensating coordinates (logged, not controlled)",
                       "unit": "/".join(sorted({coordinate_unit(c) for c in comp})),
                       "lines": [{"name": c, "y": _round(result.coord(c)[idx], 7),
                                  "color": cols[(i + len(ctrl)) % len(cols)]}
                                 for i, c in enumerate(comp)]})
    passive = set(arm.actuation.passive)
    joints = [{"name": j, "y": _round(result.q[idx, k], 6), "color": cols[k % len(cols)],
               "dash": k in passive}
              for k, j in enumerate(result.joint_names)]
    groups.append({"title": "joint angles (dashed: passive joints)", "unit": "rad",
                   "lines": joints})
    if result.tau.size:
        active = list(arm.actuation.active)
        groups.append({"title": "motor torques", "unit": "N m", "lines": [
            {"name": f"tau {result.joint_names[active[k]] if k < len(active) else k + 1}",
             "y": _round(result.tau[idx, k], 5), "color": cols[k % len(cols)]}
            for k in range(result.tau.shape[1])]})
    mu = np.asarray(result.measure)[idx]
    if np.isfinite(mu).any():
        groups.append({"title": "singularity measure mu (0: dynamic singularity)",
                       "unit": "1", "zero": True,
                       "lines": [{"name": "mu", "y": _round(mu, 5), "color": "#8e44ad"}]})
    braked = [j for j in arm.actuation.brakes if result.locked[:, j].any()]
    if braked:  # no panel for brakes that never lock
        groups.append({"title": "brake states (1: locked)", "unit": "1", "step": True,
                       "ylim": [-0.15, 1.25],
                       "lines": [{"name": result.joint_names[j],
                                  "y": result.locked[idx, j].astype(int).tolist(),
                                  "color": cols[(i + 1) % len(cols)]}
                                 for i, j in enumerate(braked)]})
    return groups


def _singularity_map(result, drawing: RunDrawing, arm) -> dict | None:
    """Both branches' maps of the controlled coordinate for a 2-link planar arm, or None."""
    from passivearm.model.planar import PlanarArm

    if not isinstance(arm, PlanarArm) or arm.n != 2 or not result.controlled:
        return None
    from passivearm.analysis.singularity import workspace_map

    reach = float(np.sum(arm.lengths))
    xs = np.linspace(-1.05 * reach, 1.05 * reach, MAP_GRID)
    ys = xs.copy()
    maps = {}
    try:
        for b in (1, -1):
            m = workspace_map(arm, list(result.controlled), xs, ys, branch=b)
            maps[str(b)] = _round(m.measure, 3)
    except PassiveArmError:
        return None
    q2 = result.q[drawing.index, 1]
    return {"xs": _round(xs, 6), "ys": _round(ys, 6), "maps": maps,
            "controlled": list(result.controlled),
            "branch": [1 if v >= 0 else -1 for v in np.sin(q2)]}


def viewer_data(result, *, arm=None, title: str | None = None,
                max_samples: int = MAX_SAMPLES) -> dict:
    """The page's data (module doc) as a JSON-serialisable dict."""
    drawing = RunDrawing.from_result(result, arm, max_samples=max_samples)
    arm = drawing.extra["arm"]
    F = len(drawing.t)
    d = drawing.dim
    data = {
        "kind": drawing.kind, "dim": d,
        "title": title or (f"{drawing.arm_name}: controlled {', '.join(result.controlled)}"
                           if result.controlled else str(drawing.arm_name)),
        "arm": drawing.arm_name, "joint_names": list(drawing.joint_names),
        "passive": drawing.passive.astype(int).tolist(),
        "brakes": drawing.brakes.astype(int).tolist(),
        "t": _round(drawing.t, 6), "index": drawing.index.tolist(),
        "points": _round(drawing.points.reshape(F, -1), 6),
        "tracked": _round(drawing.tracked, 6), "tracked_name": drawing.tracked_name,
        "plane_axes": list(drawing.plane_axes),
        "locked": drawing.locked.astype(int).tolist(),
        "target": None if drawing.target is None else _round(drawing.target, 6),
        "goal": None if drawing.goal is None else _round(drawing.goal, 6),
        "bounds": [_round(b, 6) for b in drawing.bounds()],
        "series": _series(result, drawing, arm),
        "map": _singularity_map(result, drawing, arm),
        "duration": float(drawing.t[-1] - drawing.t[0]),
        "samples": {"run": int(len(result.t)), "page": F},
    }
    if drawing.axes is not None:
        data["axes"] = _round(drawing.axes.reshape(F, -1), 4)
    return data


def _json_for_script(obj) -> str:
    """The run data for ``<script type="application/json">``
    (:func:`passivearm.safetext.script_json`: no ``</script>``, ``<!--`` or U+2028 ends it)."""
    return script_json(obj)


def render_viewer(result, *, arm=None, title: str | None = None,
                  max_samples: int = MAX_SAMPLES) -> str:
    """The viewer page of ``result`` as one HTML string (module doc)."""
    data = viewer_data(result, arm=arm, title=title, max_samples=max_samples)
    three = ""
    if data["kind"] == "spatial":
        three = f"<script>{_static('three.min.js')}</script>"
    head = html_text(data["title"])
    meta = result.meta if isinstance(result.meta, dict) else {}
    info = (f"{data['samples']['run']} samples over {data['duration']:.3f} s"
            + (f", shown {data['samples']['page']}" if data["samples"]["page"] <
               data["samples"]["run"] else "")
            + (f"; dt_control {meta['dt_control'] * 1e3:g} ms"
               if isinstance(meta.get("dt_control"), (int, float)) and
               math.isfinite(meta["dt_control"]) else ""))
    return "\n".join([
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>passivearm viewer: {head}</title>",
        f"<style>{_static('viewer.css')}</style></head><body>",
        f"<header><h1>{head}</h1><p class='meta'>{html_text(info)}</p></header>",
        "<main id='app'><noscript>The viewer needs JavaScript.</noscript></main>",
        three,
        f"<script id='run-data' type='application/json'>{_json_for_script(data)}</script>",
        f"<script>{_static('viewer.js')}</script>",
        "</body></html>\n"])


def write_viewer(result, path, *, arm=None, title: str | None = None,
                 max_samples: int = MAX_SAMPLES) -> Path:
    """Write the viewer page of ``result`` to ``path`` (atomically); returns the path."""
    text = render_viewer(result, arm=arm, title=title, max_samples=max_samples)
    atomic_write(path, lambda f: f.write(text), mode="w")
    return Path(path)
