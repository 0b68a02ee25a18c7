"""save_figure: a constrained-layout figure is laid out once and drawn once per file, and
the files are what ``Figure.savefig`` writes on its own: the PNG's bytes, and the SVG
savefig writes when the layout the PNG computed is kept for it."""

import io
import xml.etree.ElementTree as ET

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from passivearm.report.canvas import subplots
from passivearm.report.output import _METADATA, save_figure


def _figure():
    fig, axs = subplots(1, 2, figsize=(6.0, 2.5), layout="constrained")
    t = np.linspace(0.0, 2.0, 200)
    axs[0].plot(t, np.sin(3 * t), label=r"$\psi_0$ = +1.00$^\circ$")
    axs[0].set(xlabel="time t [s]", ylabel="y [m]", title="a long title on the left panel")
    axs[0].legend()
    axs[1].plot(np.cos(t), np.sin(t))
    axs[1].set(xlabel="x [m]", ylabel="y [m]")
    fig.suptitle("a figure")
    return fig


def _plain(fig, fmt):
    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": "passivearm"}):
        fig.savefig(buf, format=fmt, metadata=_METADATA[fmt])
    return buf.getvalue()


def test_one_layout_one_draw_per_file_and_the_bytes_of_savefig(tmp_path, monkeypatch):
    ref = _figure()
    png_ref = _plain(ref, "png")
    ref.set_layout_engine("none")  # the SVG in the PNG's layout
    svg_ref = _plain(ref, "svg")
    fig = _figure()
    engine = fig.get_layout_engine()
    calls = {"layout": 0, "draw": 0}
    execute, draw = engine.execute, Figure.draw

    def counted_execute(f):
        calls["layout"] += 1
        return execute(f)

    def counted_draw(self, renderer):
        calls["draw"] += 1
        return draw(self, renderer)

    monkeypatch.setattr(engine, "execute", counted_execute)
    monkeypatch.setattr(Figure, "draw", counted_draw)
    png, svg = save_figure(fig, tmp_path, "f")
    # savefig alone draws a laid-out figure twice per file (once without rendering)
    assert calls == {"layout": 1, "draw": 2}
    assert fig.get_layout_engine() is None
    assert png.read_bytes() == png_ref
    assert svg.read_bytes() == svg_ref
    root = ET.fromstring(svg.read_bytes())
    assert root.tag.endswith("svg")
    # the layout did move the axes from the default subplot positions
    assert fig.axes[0].get_position().x0 != Figure().add_subplot(121).get_position().x0


def test_a_figure_without_layout_engine_keeps_its_positions(tmp_path):
    fig, ax = subplots(1, 1, figsize=(3.0, 2.0))
    ax.plot([0, 1], [0, 1])
    before = ax.get_position().bounds
    ref = _plain(fig, "png")
    png, _ = save_figure(fig, tmp_path, "g")
    assert ax.get_position().bounds == before
    assert png.read_bytes() == ref


def test_the_layout_is_computed_at_the_png_resolution(tmp_path):
    with matplotlib.rc_context({"savefig.dpi": 150}):
        ref = _plain(_figure(), "png")
        png, _ = save_figure(fig := _figure(), tmp_path, "h")
    assert png.read_bytes() == ref
    assert fig.dpi == 100  # the figure's own resolution is restored
