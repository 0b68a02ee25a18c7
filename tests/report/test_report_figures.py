"""The report's figures look like a paper's: units on every axis, references dashed,
responses solid, and the plotted data are the runs' data."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from passivearm.errors import ConfigError  # noqa: E402
from passivearm.experiments import EXPERIMENTS, ExperimentResult  # noqa: E402
from passivearm.report.figures import PLOTTERS, figures_for, register_plotter  # noqa: E402


@pytest.fixture(scope="module")
def results():
    return {n: EXPERIMENTS[n](quick=True) for n in ("fig4a", "fig5b", "fig6", "fig7")}


def _data_axes(fig):
    return [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]


@pytest.mark.parametrize("name", ["fig4a", "fig5b", "fig6", "fig7"])
def test_every_axis_has_units(results, name):
    for _, fig in figures_for(results[name]):
        for ax in _data_axes(fig):
            assert "[" in ax.get_xlabel() and "]" in ax.get_xlabel(), ax.get_xlabel()
            assert "[" in ax.get_ylabel() and "]" in ax.get_ylabel(), ax.get_ylabel()
        plt.close(fig)


def test_step_target_dashed_and_responses_solid_with_the_runs_data(results):
    res = results["fig4a"]
    [(name, fig)] = figures_for(res)
    assert name == "fig4a"
    ax = fig.axes[0]
    target = [ln for ln in ax.get_lines() if ln.get_label() == "target"]
    assert len(target) == 1 and target[0].get_linestyle() == "--"
    np.testing.assert_allclose(target[0].get_ydata(), 0.05)
    solid = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]
    assert len(solid) == 2
    for ln, (run, sim) in zip(solid, res.runs.items(), strict=True):
        np.testing.assert_allclose(ln.get_ydata(), sim.coord("y"))
        assert run.replace("_", " ") in ln.get_label()
    plt.close(fig)


def test_tracking_marks_start_and_reversal(results):
    res = results["fig5b"]
    [(_, fig)] = figures_for(res)
    ax = fig.axes[0]
    vlines = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":"]
    xs = sorted(float(ln.get_xdata()[0]) for ln in vlines)
    assert xs == pytest.approx(res.params["events_s"][:2])
    texts = [t.get_text() for t in ax.texts]
    assert "start" in texts and "reversal" in texts
    ref = [ln for ln in ax.get_lines() if ln.get_label() == "reference"]
    assert ref[0].get_linestyle() == "--"
    plt.close(fig)


def test_stick_diagram_draws_the_arm_at_intervals(results):
    res = results["fig6"]
    [(_, fig)] = figures_for(res)
    for ax, run in zip(fig.axes[:2], res.runs, strict=True):
        times, frames = res.data["sticks"][run]
        links = [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 3
                 and ln.get_linestyle() == "-"]
        assert len(links) == len(times)
        np.testing.assert_allclose(links[-1].get_xydata(), frames[-1])
    plt.close(fig)


def test_singularity_map_has_zero_sets_and_initial_posture(results):
    res = results["fig7"]
    [(_, fig)] = figures_for(res)
    axes = _data_axes(fig)
    assert len(axes) == 4
    for ax in axes:
        stars = [ln for ln in ax.get_lines() if ln.get_marker() == "*"]
        assert stars and tuple(stars[0].get_xydata()[0]) == pytest.approx((0.4, 0.0))
        # two contour sets: the measure's zero set (solid black) and the closed form's
        # (dashed white), each with line segments
        from matplotlib.contour import ContourSet

        sets = [c for c in ax.collections if isinstance(c, ContourSet)]
        assert len(sets) == 2
        assert all(len(c.get_paths()) and len(c.get_paths()[0].vertices) > 10 for c in sets)
    plt.close(fig)


def test_unknown_kind_without_runs_is_an_error_and_plotters_register():
    with pytest.raises(ConfigError, match="no plotter"):
        figures_for(ExperimentResult(name="x", caption="c", kind="mystery"))

    @register_plotter("mystery")
    def _p(result):
        fig = plt.figure()
        return [("mystery", fig)]

    try:
        [(n, fig)] = figures_for(ExperimentResult(name="x", caption="c", kind="mystery"))
        assert n == "mystery"
        plt.close(fig)
    finally:
        PLOTTERS.pop("mystery")


def test_no_module_switches_the_backend_or_needs_pyplot():
    """Importing and drawing leaves matplotlib's backend alone (no matplotlib.use, no pyplot):
    a fresh interpreter with an interactive backend requested keeps it."""
    import subprocess
    import sys
    from pathlib import Path

    src = Path(__file__).resolve().parents[2] / "src"
    assert not [p for p in src.rglob("*.py") if "matplotlib.use(" in p.read_text()]
    code = ("import matplotlib; matplotlib.rcParams['backend'] = 'template'\n"
            "import sys, passivearm.report.figures, passivearm.report.motion\n"
            "from passivearm.report.canvas import subplots\n"
            "fig, ax = subplots(figsize=(2, 2)); ax.plot([0, 1]); fig.savefig(sys.argv[1])\n"
            "print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)\n")
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        png = Path(d) / "f.png"
        p = subprocess.run([sys.executable, "-c", code, str(png)], capture_output=True,
                           text=True, timeout=300)
        assert p.returncode == 0, p.stderr
        assert p.stdout.split() == ["template", "False"]
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
