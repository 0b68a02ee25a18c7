"""Figures a person reads at a glance (issue 14): no empty brake panel, the switching figure
marks the switches and the reference, the stick legend explains locked vs released postures,
goto's figures share the report's style."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from passivearm import CouplingController, Step, paper_arm, simulate  # noqa: E402
from passivearm.experiments import EXPERIMENTS, ExperimentResult  # noqa: E402
from passivearm.report.figures import STYLE, figures_for  # noqa: E402


def _ylabels(fig):
    return [ax.get_ylabel() for ax in fig.axes]


def test_no_brake_panel_without_a_locked_brake():
    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    res = simulate(arm, CouplingController(arm, ["y"], reference=Step([0.02])), q0=q0,
                   duration=0.2)
    assert not res.locked.any()
    [(_, fig)] = figures_for(ExperimentResult("free", "no brake", "timeseries",
                                              runs={"run": res}))
    assert not any("brake" in y for y in _ylabels(fig))
    assert len(fig.axes) == len(res.coord_names) + 1  # the coordinates and the torque
    plt.close(fig)
    locked = simulate(arm, CouplingController(arm, ["y"], reference=Step([0.02])), q0=q0,
                      duration=0.2, locked=["psi"])
    [(_, fig)] = figures_for(ExperimentResult("held", "brake", "timeseries",
                                              runs={"run": locked}))
    assert any("brake locked" in y for y in _ylabels(fig))
    plt.close(fig)


@pytest.fixture(scope="module")
def switching():
    return EXPERIMENTS["switching"](quick=True)


def test_switching_figure_marks_switch_times_and_the_reference(switching):
    [(_, fig)] = figures_for(switching)
    events = switching.data["events"]
    assert len(events) >= 2 and events[0][1] == "x controlled"
    for ax in fig.axes:
        xs = {round(float(ln.get_xdata()[0]), 9) for ln in ax.get_lines()
              if ln.get_linestyle() == ":" and len(set(ln.get_xdata())) == 1}
        for t, _ in events:
            assert round(t, 9) in xs
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert "x controlled" in texts and "y controlled" in texts
    # the task reference y_d(t) is drawn (dashed black) and is what the run followed
    ax_y = fig.axes[1]
    [ref] = [ln for ln in ax_y.get_lines() if ln.get_label().startswith("reference y")]
    assert ref.get_linestyle() == "--"
    sw = switching.runs["switching"]
    np.testing.assert_allclose(ref.get_ydata(), 0.2 + 0.05 * sw.t, atol=1e-9)
    # the x-controlled spans are shaded between the switches
    (t0, t1, label), = switching.data["intervals"]
    assert label == "x controlled" and t0 == pytest.approx(events[0][0])
    plt.close(fig)


def test_stick_legend_explains_locked_and_released_postures():
    res = EXPERIMENTS["fig6"](quick=True)
    [(_, fig)] = figures_for(res)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any("brake locked" in s for s in labels)
    assert any("brake released" in s for s in labels)
    # the grey postures are exactly those before the release (the run's brake states)
    t_rel = res.params["release_time_s"]
    times, _ = res.data["sticks"]["psi_pos"]
    grey = [ln for ln in fig.axes[0].get_lines() if ln.get_color() == "0.6"
            and ln.get_linestyle() == "-"]
    assert len(grey) == int(np.sum(np.asarray(times) < t_rel - 1e-9))
    plt.close(fig)


def test_goto_figures_in_the_report_style():
    from passivearm.model.planar import paper_arm as arm_
    from passivearm.motion.run import goto
    from passivearm.report.motion import plot_stick, plot_timeseries

    arm = arm_(torque_limit=30.0)
    q0 = arm.inverse_kinematics(0.4, 0.0)
    run = goto(arm, (0.3, 0.1), q0=q0, time_limit=12.0)
    for fig in (plot_timeseries(run), plot_stick(arm, run)):
        ax = fig.axes[0]
        assert ax.title.get_fontfamily() == [STYLE["font.family"]]
        for a in fig.axes:
            assert "[" in a.get_ylabel()
        assert ax.get_legend() is not None
        plt.close(fig)
