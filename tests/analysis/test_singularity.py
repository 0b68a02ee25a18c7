"""Dynamic-singularity maps: the compiled maps equal the readable measure, and the measure's
zero set is the paper's closed form (docs/method.md section 5)."""

import numpy as np
import pytest

from passivearm.analysis import SingularityMap, closed_form_paper, measure_grid, workspace_map
from passivearm.control.law import measure_scales, singularity_measure
from passivearm.errors import ConfigError, ModelError
from passivearm.model.planar import PlanarArm, paper_arm


def _readable(arm, names, q):
    c = arm.coordinates(names)
    return singularity_measure(arm.mass_matrix(q), c.jacobian(q), passive=arm.actuation.passive,
                               row_scale=measure_scales(c))


@pytest.mark.parametrize("names", [["y"], ["x"], ["theta"]])
@pytest.mark.parametrize("parallel", [True, False])
def test_grid_equals_readable_measure(names, parallel):
    arm = paper_arm()
    q1 = np.linspace(-3.0, 3.0, 23)
    q2 = np.linspace(-3.1, 3.1, 17)
    G = measure_grid(arm, names, q1, q2, parallel=parallel)
    assert G.shape == (q2.size, q1.size)
    ref = np.array([[_readable(arm, names, np.array([a, b])) for a in q1] for b in q2])
    np.testing.assert_allclose(G, ref, rtol=1e-12, atol=1e-14)


def test_grid_three_link_uses_q_rest_and_gravity():
    arm = PlanarArm([1.0, 2.0, 0.5], [0.3, 0.4, 0.2], passive=[2], gravity=(0, -9.81))
    q1 = np.linspace(-1, 1, 5)
    q2 = np.linspace(-2, 2, 7)
    G = measure_grid(arm, ["x", "y"], q1, q2, q_rest=[0.7])
    ref = np.array([[_readable(arm, ["x", "y"], np.array([a, b, 0.7])) for a in q1]
                    for b in q2])
    np.testing.assert_allclose(G, ref, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("names,sign", [("y", 1.0), ("x", -1.0)])
def test_measure_is_closed_form_times_positive_factor(names, sign):
    """mu = sign * c * m2 L^3 / (|M_p| |J_y|): the zero sets coincide."""
    arm = paper_arm(rotor_inertia=[0.5, 0.0], viscous=[7.0, 0.0])  # m1, J_M, D1 irrelevant
    q1 = np.linspace(-np.pi, np.pi, 181)
    q2 = np.linspace(-np.pi, np.pi, 181)
    G = measure_grid(arm, [names], q1, q2)
    PHI, PSI = np.meshgrid(q1, q2)
    c = closed_form_paper(names, PHI, PSI)
    m2, L = 1.0, 0.3
    Mp = np.stack([m2 * L**2 / 3 + 0.5 * m2 * L**2 * np.cos(PSI),
                   np.full_like(PSI, m2 * L**2 / 3)])
    if names == "y":
        J = L * np.stack([np.cos(PHI) + np.cos(PHI + PSI), np.cos(PHI + PSI)])
    else:
        J = -L * np.stack([np.sin(PHI) + np.sin(PHI + PSI), np.sin(PHI + PSI)])
    # each controlled row is divided by max(|J_y|, c), c its characteristic size
    ok = np.linalg.norm(J, axis=0) > 1e-6
    c_row = measure_scales(arm.coordinates([names]))[0]
    assert 0.05 < c_row <= 0.1 * L * np.sqrt(5) + 1e-12  # a tenth of the row's largest norm
    factor = m2 * L**3 / (np.linalg.norm(Mp, axis=0)
                          * np.maximum(np.linalg.norm(J, axis=0), c_row))
    np.testing.assert_allclose(G[ok], sign * c[ok] * factor[ok], rtol=1e-10, atol=1e-13)
    # the sign changes of the measure along every row are those of the closed form
    sg, sc = np.sign(G), sign * np.sign(c)
    strong = (np.abs(c) > 1e-9) & ok
    assert np.array_equal(sg[strong], sc[strong])
    assert np.count_nonzero(np.diff(np.sign(G), axis=1)) > 50  # the map does cross zero


def test_complementary_away_from_origin():
    """Paper's observation: where y is singular, x is not (apart from the origin)."""
    arm = paper_arm()
    xs = np.linspace(-0.58, 0.58, 59)
    for branch in (1, -1):
        my = workspace_map(arm, ["y"], xs, xs, branch=branch).measure
        mx = workspace_map(arm, ["x"], xs, xs, branch=branch).measure
        X, Y = np.meshgrid(xs, xs)
        far = np.hypot(X, Y) > 0.05
        both_small = (np.abs(my) < 1e-3) & (np.abs(mx) < 1e-3) & far
        assert not both_small.any()


@pytest.mark.parametrize("branch", [1, -1])
def test_workspace_map_matches_inverse_kinematics(branch, tmp_path):
    arm = paper_arm()
    xs = np.linspace(-0.65, 0.65, 27)
    ys = np.linspace(-0.5, 0.6, 19)
    m = workspace_map(arm, ["y"], xs, ys, branch=branch)
    assert m.measure.shape == (ys.size, xs.size)
    inner, outer = arm.reach()
    for j, y in enumerate(ys):
        for i, x in enumerate(xs):
            d = np.hypot(x, y)
            if d > outer + 1e-9:
                assert np.isnan(m.measure[j, i])
                continue
            q = arm.inverse_kinematics(x, y, branch=branch)
            np.testing.assert_allclose([m.q1[j, i], m.q2[j, i]], q, rtol=0, atol=1e-15)
            np.testing.assert_allclose(arm.tip(q), [x, y], atol=1e-12)
            assert m.measure[j, i] == pytest.approx(_readable(arm, ["y"], q), rel=1e-12,
                                                    abs=1e-14)
    assert m.to_npz(tmp_path / "map.npz") == tmp_path / "map.npz"
    back = SingularityMap.from_npz(tmp_path / "map.npz")
    old = SingularityMap.load_npz(m.save_npz(tmp_path / "old.npz"))  # the earlier names
    np.testing.assert_array_equal(old.measure, m.measure)
    np.testing.assert_array_equal(back.measure, m.measure)
    assert back.controlled == ("y",) and back.branch == branch and back.arm == arm.name
    data = np.genfromtxt(m.to_csv(tmp_path / "map.csv"), delimiter=",", skip_header=2)
    np.testing.assert_array_equal(data[:, 2].reshape(m.measure.shape), m.measure)


def test_paper_initial_posture_is_regular_for_both_choices():
    arm = paper_arm()
    for branch in (1, -1):
        for name in ("x", "y"):
            m = workspace_map(arm, [name], [0.4], [0.0], branch=branch)
            assert abs(m.measure[0, 0]) > 0.05


def test_bad_input():
    arm = paper_arm()
    with pytest.raises(ConfigError):
        workspace_map(arm, ["y"], [0.1], [0.1], branch=0)
    with pytest.raises(ConfigError):
        closed_form_paper("r", 0.1, 0.2)
    with pytest.raises(ModelError):
        workspace_map(PlanarArm([1, 1, 1], [1, 1, 1], passive=[1, 2]), ["x", "y"], [0.1],
                      [0.1])


def test_workspace_map_on_every_core_equals_one_core_from_the_threshold_on(monkeypatch):
    """A grid of PARALLEL_MIN_POINTS points or more runs on the threads (the parallel
    kernel), a smaller one on one core; both give one core's numbers."""
    import passivearm.analysis.singularity as sg

    def no_threads(*args):
        raise AssertionError("a small grid ran the parallel kernel")

    with monkeypatch.context() as mp:  # the viewer's grid stays on one core
        mp.setattr(sg, "workspace_map_kernel", no_threads)
        xs81 = np.linspace(-0.65, 0.65, 81)
        assert np.isfinite(workspace_map(paper_arm(), ["y"], xs81, xs81).measure).any()

    arm = paper_arm()
    side = int(np.ceil(np.sqrt(sg.PARALLEL_MIN_POINTS)))
    xs = np.linspace(-0.65, 0.65, side)
    a = workspace_map(arm, ["y"], xs, xs, branch=-1)
    b = workspace_map(arm, ["y"], xs, xs, branch=-1, parallel=False)
    np.testing.assert_array_equal(a.measure, b.measure)
    np.testing.assert_array_equal(a.q2, b.q2)
    assert np.isfinite(a.measure).mean() > 0.5
    assert sg.workspace_map_kernel.signatures  # the threads ran
