"""Animations of a run: GIF (pillow, always) or MP4 (imageio-ffmpeg's bundled ffmpeg).

Frame k of the video shows the run at time

    t_k = t_0 + k * speed / fps,    k = 0 .. K-1,   K = floor((t_end - t_0) fps / speed) + 1

(sample and hold: the last sample at or before t_k), so ``speed = 1`` is real time and
``speed = 0.25`` four times slower; the video lasts K / fps seconds. A GIF stores each
frame's delay in hundredths of a second, so for GIF the frame rate used is
100 / round(100 / fps) (30 -> 33.3 fps): the motion keeps the requested speed exactly.

Planar arms are drawn in their plane, arms from URDF/MJCF files in 3-D (mplot3d). Drawn:
links, the base, active joints (filled blue discs, "motor"), passive joints (white discs with
an orange ring; a red square while the brake holds), the tip's path so far, the target
(star for a goal point, dashed line for one controlled tip coordinate), the time and, below
the arm, the controlled coordinates against their references with a cursor at t_k.
The file is written to a temporary name beside ``path`` and renamed when complete.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from passivearm._optional import require
from passivearm.errors import ConfigError, PassiveArmError
from passivearm.sim.result import coordinate_unit
from passivearm.viewer.drawing import RunDrawing

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

ACTIVE = "#1f4e9c"
PASSIVE = "#e67e22"
LOCKED = "#c0392b"
LINK = "#555555"
TRACE = "#2e8b57"
TARGET = "#d4a017"


#: matplotlib settings of the animations: the report's look (serif, inward ticks), sized for
#: video frames
STYLE: dict[RcKeyType, Any] = {
    "font.family": "serif", "font.size": 9, "axes.titlesize": 9, "axes.labelsize": 9,
    "legend.fontsize": 8, "xtick.direction": "in", "ytick.direction": "in",
    "xtick.top": True, "ytick.right": True, "axes.grid": False, "lines.linewidth": 1.3}


def require_imageio():
    """imageio (v2 API), or :class:`~passivearm.errors.MissingDependencyError` naming the
    ``viz`` extra (one line; the CLI exits 2). Only MP4 needs it."""
    return require("imageio.v2", "viz", "an MP4 animation (a .gif does not)")


def frame_times(t0: float, t_end: float, fps: float, speed: float) -> np.ndarray:
    """Run times t_k of the video frames (module doc), s."""
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError(f"--fps must be a positive number of frames per second, got {fps}")
    if not (math.isfinite(speed) and speed > 0):
        raise ConfigError(f"--speed must be positive (1 real time, 0.25 four times slower), "
                          f"got {speed}")
    K = int(math.floor((t_end - t0) * fps / speed + 1e-9)) + 1
    return t0 + np.arange(K) * (speed / fps)


def gif_fps(fps: float) -> float:
    """The frame rate a GIF can hold: 100 / round(100 / fps), at most 50."""
    return 100.0 / max(2, round(100.0 / fps))


class _Figure:
    """The matplotlib figure of one animation, updated frame by frame."""

    def __init__(self, result, drawing: RunDrawing, *, size, dpi, speed, title):
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.d = drawing
        self.res = result
        self.speed = speed
        self._background = None
        with matplotlib.rc_context(STYLE):
            # a Figure of its own (no pyplot, no backend switch) drawn by Agg into memory
            self.fig = fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
            self.canvas = FigureCanvasAgg(fig)
            spatial = drawing.kind == "spatial"
            gs = fig.add_gridspec(2, 1, height_ratios=(3.2, 1.0), hspace=0.28,
                                  left=0.09, right=0.84, top=0.93, bottom=0.09)
            if spatial:
                self.ax = fig.add_subplot(gs[0], projection="3d")
            else:
                self.ax = fig.add_subplot(gs[0])
            self.ts = fig.add_subplot(gs[1])
            self._setup_arm(spatial)
            self._setup_strip()
            fig.suptitle(title, fontsize=8)

    # -- the arm --------------------------------------------------------------------------
    def _setup_arm(self, spatial):
        d, ax = self.d, self.ax
        lo, hi = d.bounds()
        from matplotlib.lines import Line2D

        if spatial:
            ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(min(lo[2], 0.0), hi[2]),
                   xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
            ax.set_box_aspect(np.maximum(hi - np.minimum(lo, [lo[0], lo[1], 0.0]), 1e-3))
            ax.view_init(elev=22, azim=-58)
            ax.tick_params(labelsize=6)
            self.links, = ax.plot([], [], [], "-", color=LINK, lw=4, solid_capstyle="round")
            self.trace, = ax.plot([], [], [], "-", color=TRACE, lw=1.0)
            self.base, = ax.plot([0], [0], [0], "ks", ms=7)
        else:
            # widen the shorter side so that one metre is as long on both axes
            pos = ax.get_position()
            fw, fh = self.fig.get_size_inches()
            box = (pos.width * fw) / (pos.height * fh)
            c, span = (lo + hi) / 2, hi - lo
            if span[0] / span[1] < box:
                span[0] = span[1] * box
            else:
                span[1] = span[0] / box
            ax.set(xlim=(c[0] - span[0] / 2, c[0] + span[0] / 2),
                   ylim=(c[1] - span[1] / 2, c[1] + span[1] / 2),
                   xlabel=f"{d.plane_axes[0]} [m]", ylabel=f"{d.plane_axes[1]} [m]")
            ax.set_aspect("equal", adjustable="box")
            ax.grid(True, alpha=0.2)
            self.links, = ax.plot([], [], "-", color=LINK, lw=5, solid_capstyle="round",
                                  zorder=3)
            self.trace, = ax.plot([], [], "-", color=TRACE, lw=1.1, zorder=2)
            ax.plot([0], [0], "ks", ms=9, zorder=4)
        self.joint_art = []
        for j in range(len(d.joint_names)):
            style = self._joint_style(j, False)
            if spatial:
                art, = ax.plot([], [], [], ls="none", zorder=5, **style)
            else:
                art, = ax.plot([], [], ls="none", zorder=5, **style)
            self.joint_art.append(art)
        self.tip_art, = (ax.plot([], [], [], "o", color="k", ms=4) if spatial else
                         ax.plot([], [], "o", color="k", ms=4, zorder=6))
        self.goal_art = self.ref_lines = None
        if d.target is not None:
            if d.goal is not None:
                g = d.goal
                if spatial:
                    ax.plot([g[0]], [g[1]], [g[2]], "*", color=TARGET, mec="k", ms=12)
                else:
                    ax.plot([g[0]], [g[1]], "*", color=TARGET, mec="k", ms=14, zorder=6)
            elif spatial or np.isfinite(d.target).any(axis=0).all():
                self.goal_art, = (ax.plot([], [], [], "*", color=TARGET, mec="k", ms=12)
                                  if spatial else
                                  ax.plot([], [], "*", color=TARGET, mec="k", ms=14,
                                          zorder=6))
            else:
                axis = int(np.flatnonzero(np.isfinite(d.target).any(axis=0))[0])
                self.ref_axis = axis
                self.ref_lines = (ax.axhline(np.nan, color=TARGET, ls="--", lw=1.3)
                                  if axis == 1 else
                                  ax.axvline(np.nan, color=TARGET, ls="--", lw=1.3))
        self.stamp = (ax.text2D(0.02, 0.97, "", transform=ax.transAxes, fontsize=9,
                                va="top", family="monospace") if spatial else
                      ax.text(0.02, 0.97, "", transform=ax.transAxes, fontsize=9, va="top",
                              family="monospace"))
        self.brake_text = (ax.text2D(0.98, 0.97, "", transform=ax.transAxes, fontsize=8,
                                     va="top", ha="right") if spatial else
                           ax.text(0.98, 0.97, "", transform=ax.transAxes, fontsize=8,
                                   va="top", ha="right"))
        handles = [Line2D([], [], ls="none", **self._joint_style(None, False, "active")),
                   Line2D([], [], ls="none", **self._joint_style(None, False, "passive"))]
        if d.brakes.any():
            handles.append(Line2D([], [], ls="none", **self._joint_style(None, True,
                                                                          "passive")))
        handles.append(Line2D([], [], color=TRACE, lw=1.1, label=f"{d.tracked_name} path"))
        if d.target is not None:
            handles.append(Line2D([], [], color=TARGET, marker="*", mec="k", ls=(
                "none" if (d.goal is not None or self.goal_art is not None) else "--"),
                label="target"))
        if spatial:
            ax.legend(handles=handles, loc="upper right", bbox_to_anchor=(1.12, 1.0),
                      fontsize=6.5, framealpha=0.85)
        else:
            ax.legend(handles=handles, loc="lower left", fontsize=6.5, framealpha=0.85)

    def _joint_style(self, j, locked, kind=None):
        d = self.d
        if kind is None:
            kind = "passive" if d.passive[j] else "active"
        if kind == "active":
            return dict(marker="o", ms=10, mfc=ACTIVE, mec="white", mew=1.2,
                        label="active joint (motor)")
        if locked:
            return dict(marker="s", ms=10, mfc=LOCKED, mec="k", mew=1.0,
                        label="passive joint, brake locked")
        brake = d.brakes[j] if j is not None else d.brakes.any()
        return dict(marker="o", ms=10, mfc="white", mec=PASSIVE, mew=2.4,
                    label="passive joint" + (", brake released" if brake else " (free)"))

    # -- the strip below: controlled coordinates and references ------------------------------
    def _setup_strip(self):
        res, ts = self.res, self.ts
        names = list(res.controlled) or list(res.coord_names[:1])
        self.cursor = ts.axvline(res.t[0], color="k", lw=0.9)
        from matplotlib.lines import Line2D

        handles = []
        has_ref = False
        for i, c in enumerate(names):
            col = ("#1f4e9c", "#c0392b", "#2e8b57", "#8e44ad", "#d35400")[i % 5]
            y = self._coord_series(c)
            if y is not None:
                handles += ts.plot(res.t, y, color=col, lw=1.1, label=c)
            if c in res.controlled and np.isfinite(res.ref[:, res.controlled.index(c)]).any():
                ts.plot(res.t, res.ref[:, res.controlled.index(c)], "--", color=col, lw=0.9)
                has_ref = True
        if has_ref:
            handles.append(Line2D([], [], color="0.3", ls="--", lw=0.9, label="reference"))
        units = {coordinate_unit(c) for c in names}
        ts.set(xlim=(res.t[0], res.t[-1] if res.t[-1] > res.t[0] else res.t[0] + 1),
               xlabel="time t [s]", ylabel=f"controlled [{'/'.join(sorted(units))}]")
        ts.tick_params(labelsize=7)
        ts.grid(True, alpha=0.25)
        if handles:
            ts.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.005, 1.0),
                      fontsize=6.5, frameon=False, borderaxespad=0.0)

    def _coord_series(self, c):
        res = self.res
        if c in res.coord_names:
            return res.coord(c)
        if c in res.joint_names:
            return res.q[:, res.joint_names.index(c)]
        try:
            arm = self.d.extra["arm"]
            cs = arm.coordinates([c])
            return np.array([cs.value(q)[0] for q in res.q])
        except (PassiveArmError, KeyError):
            return None

    # -- one frame ------------------------------------------------------------------------
    def update(self, k: int, t_video: float):
        d = self.d
        pts = d.points[k]
        tracked = d.tracked if d.tracked is not None else d.tip
        spatial = d.kind == "spatial"
        if spatial:
            self.links.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
            tr = tracked[: k + 1]
            self.trace.set_data_3d(tr[:, 0], tr[:, 1], tr[:, 2])
            self.tip_art.set_data_3d([tr[-1, 0]], [tr[-1, 1]], [tr[-1, 2]])
        else:
            self.links.set_data(pts[:, 0], pts[:, 1])
            tr = tracked[: k + 1]
            self.trace.set_data(tr[:, 0], tr[:, 1])
            self.tip_art.set_data([pts[-1, 0]], [pts[-1, 1]])
        for j, art in enumerate(self.joint_art):
            o = pts[j + 1]
            locked = bool(d.locked[k, j])
            st = self._joint_style(j, locked)
            art.set_marker(st["marker"])
            art.set_markerfacecolor(st["mfc"])
            art.set_markeredgecolor(st["mec"])
            art.set_markeredgewidth(st["mew"])
            if spatial:
                art.set_data_3d([o[0]], [o[1]], [o[2]])
            else:
                art.set_data([o[0]], [o[1]])
        if d.target is not None and d.goal is None:
            tg = d.target[k]
            if self.goal_art is not None:
                if spatial:
                    tg = np.where(np.isfinite(tg), tg, tracked[k])
                    self.goal_art.set_data_3d([tg[0]], [tg[1]], [tg[2]])
                else:
                    self.goal_art.set_data([tg[0]], [tg[1]])
            elif self.ref_lines is not None:
                v = tg[self.ref_axis]
                if self.ref_axis == 1:
                    self.ref_lines.set_ydata([v, v])
                else:
                    self.ref_lines.set_xdata([v, v])
        sp = "" if abs(self.speed - 1) < 1e-12 else f"  ({self.speed:.3g}x speed)"
        self.stamp.set_text(f"t = {d.t[k]:6.3f} s{sp}")
        braked = [j for j in range(len(d.joint_names)) if d.brakes[j]]
        self.brake_text.set_text("\n".join(
            f"{d.joint_names[j]}: brake {'LOCKED' if d.locked[k, j] else 'released'}"
            for j in braked))
        self.brake_text.set_color(LOCKED if any(d.locked[k, j] for j in braked) else "0.2")
        self.cursor.set_xdata([d.t[k], d.t[k]])

    def dynamic(self):
        """The artists that change from frame to frame (redrawn over a cached background)."""
        arts = [self.links, self.trace, self.tip_art, *self.joint_art, self.stamp,
                self.brake_text, self.cursor]
        arts += [a for a in (self.goal_art, self.ref_lines) if a is not None]
        return arts

    def rgb(self) -> np.ndarray:
        """The frame as (H, W, 3) uint8: the static background drawn once (blitting)."""
        canvas = self.canvas
        if self._background is None:
            for a in self.dynamic():
                a.set_animated(True)
            self.ax.set_autoscale_on(False)
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.fig.bbox)
        canvas.restore_region(self._background)
        for a in self.dynamic():
            a.axes.draw_artist(a)
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    def close(self):
        self.fig.clear()


def _write_gif(path, fig, count: int, rate: float, progress=None) -> None:
    """Frames 0..count-1 of ``fig`` as a looping GIF, each shown 1/rate s (Pillow, streamed:
    the frames are drawn as Pillow asks for them). Each frame gets its own 256-colour
    palette by fast octree quantization, undithered (the drawings are flat colours and
    their antialiasing; Pillow's default, median cut, took ten times as long)."""
    from PIL import Image

    # the enums of Pillow >= 9.1 (imageio admits older Pillows, which have the constants)
    method = getattr(Image, "Quantize", Image).FASTOCTREE
    dither = getattr(Image, "Dither", Image).NONE

    def frame(k):
        fig.update(k, k / rate)
        img = Image.fromarray(fig.rgb()).quantize(256, method=method, dither=dither)
        if progress is not None:
            progress(k + 1, count)
        return img

    first = frame(0)
    rest = (frame(k) for k in range(1, count))
    first.save(path, format="GIF", save_all=True, append_images=rest, loop=0,
               duration=int(round(1000.0 / rate)), disposal=1, optimize=False)


def animate(result, path, *, arm=None, fps: float = 30.0, speed: float = 1.0,
            size=(768, 576), dpi: int = 96, max_frames: int | None = None,
            title: str | None = None, progress=None) -> Path:
    """Write the animation of ``result`` to ``path`` (module doc); returns the path.

    Parameters
    ----------
    result : :class:`~passivearm.sim.SimResult`.  path : ``.gif`` or ``.mp4``.
    arm : the arm to draw with (an Arm or a name, :func:`~passivearm.viewer.drawing.
        resolve_arm`); default the one recorded in the run.
    fps : video frames per second.  speed : run seconds per video second (1 = real time).
    size : (width, height) in pixels (MP4: multiples of 16).  dpi : drawing resolution.
    max_frames : if the video would have more frames, ``speed`` is raised to fit (and the
        time stamp says so).  title : the line above the figure (default: arm and run).
    progress : ``progress(done, total)`` after each frame drawn (frames), e.g. a progress
        line (:class:`passivearm._progress.Progress`).

    Raises :class:`~passivearm.errors.ConfigError` for another extension or bad numbers,
    :class:`~passivearm.errors.MissingDependencyError` for an ``.mp4`` without imageio and
    imageio-ffmpeg (the ``viz`` extra; a ``.gif`` needs Pillow only, as matplotlib does).
    """
    path = Path(path)
    fmt = path.suffix.lower()
    if fmt not in (".gif", ".mp4"):
        raise ConfigError(f"--out {path}: the animation must be a .gif or an .mp4 file")
    if fmt == ".mp4":  # a GIF needs Pillow only (with matplotlib, in the base install)
        iio = require_imageio()
        require("imageio_ffmpeg", "viz", "an MP4 animation (a .gif does not)")
    rate = gif_fps(fps) if fmt == ".gif" else float(fps)
    t = np.asarray(result.t)
    if t.size == 0:
        raise ConfigError("the run has no samples to animate")
    times = frame_times(float(t[0]), float(t[-1]), rate, speed)
    if max_frames is not None and times.size > max_frames:
        speed = (float(t[-1]) - float(t[0])) * rate / max(1, max_frames - 1) * (1 + 1e-9)
        times = frame_times(float(t[0]), float(t[-1]), rate, speed)
    drawing = RunDrawing.from_result(result, arm, times=times)
    if title is None:
        ctrl = ", ".join(result.controlled)
        title = (f"{drawing.arm_name or 'arm'}: controlled {ctrl}" if ctrl else
                 f"{drawing.arm_name or 'arm'}")
    fig = _Figure(result, drawing, size=size, dpi=dpi, speed=speed, title=title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f".part{fmt}")
    os.close(fd)
    try:
        if fmt == ".gif":
            _write_gif(tmp, fig, times.size, rate, progress)
        else:
            writer = iio.get_writer(tmp, format="FFMPEG", mode="I", fps=rate,
                                    codec="libx264", pixelformat="yuv420p", quality=7,
                                    macro_block_size=16, ffmpeg_log_level="error")
            try:
                for k in range(times.size):
                    fig.update(k, k / rate)
                    writer.append_data(fig.rgb())
                    if progress is not None:
                        progress(k + 1, times.size)
            finally:
                writer.close()
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        fig.close()
    return path
