"""Switching the controlled component (docs/method.md section 5): a y-tracking motion that fails
with y fixed succeeds when the supervisor controls x through y's singular region."""

import numpy as np
import pytest

from passivearm import paper_arm
from passivearm.control import singularity_measure
from passivearm.errors import ConfigError
from passivearm.motion.switching import SwitchingController, switching_example


@pytest.fixture(scope="module")
def example():
    return switching_example(duration=4.0)


def test_fixed_choice_fails_at_the_y_singularity(example):
    assert "dynamic singularity" in example["fixed_error"]
    fixed = example["fixed"]
    assert fixed.t[-1] < 3.0
    # the failing posture is on y's singular set: (1/2) cos(psi) cos(phi+psi) = cos(phi)/3
    phi, psi = fixed.q[-1]
    assert abs(0.5 * np.cos(psi) * np.cos(phi + psi) - np.cos(phi) / 3) < 2e-3


def test_switching_succeeds_and_tracks_again(example):
    res = example["switching"]
    ref = example["reference"]
    names = [c for _, c in example["switches"]]
    assert names[:3] == [("y",), ("x",), ("y",)]
    e = res.coord("y") - np.array([ref(t)[0][0] for t in res.t])
    assert abs(e[-1]) < 1e-5
    assert example["peak_torque"] < 30.0
    # the choice in use is never near its singular set
    assert np.abs(res.measure).min() > 0.05
    # and y was really singular while x was in control
    arm = paper_arm()
    t_x, t_y = example["switches"][1][0], example["switches"][2][0]
    k = (res.t > t_x) & (res.t < t_y)
    mu_y = [singularity_measure(arm.mass_matrix(q), arm.coordinates(["y"]).jacobian(q),
                                passive=[1]) for q in res.q[k][::20]]
    assert min(abs(m) for m in mu_y) < 0.01


def test_commanded_motion_is_continuous_at_a_switch(example):
    """The new choice's reference starts at the measured value, velocity and acceleration,
    so the torque does not jump when the controlled coordinate changes."""
    res = example["switching"]
    typical = np.abs(np.diff(res.tau[:, 0])).max()
    for t, _ in example["switches"][1:]:
        k = int(round(t / (res.t[1] - res.t[0])))
        jump = abs(res.tau[k, 0] - res.tau[k - 1, 0])
        assert jump < 0.02 and jump <= typical + 1e-12


def test_options_are_checked():
    arm = paper_arm()
    with pytest.raises(ConfigError):
        SwitchingController(arm, (("y",),), target=[0.1])
    with pytest.raises(ConfigError):
        SwitchingController(arm, (("y",), ("x",)), target=[0.1], mu_low=0.3, mu_high=0.2)
    with pytest.raises(ConfigError):
        SwitchingController(arm, (("y",), ("x",)))


def test_the_law_gets_writable_row_scales_equal_to_measure_scales(monkeypatch):
    """The kernels see one array type from every caller (a read-only one compiles them a
    second time); the values are measure_scales'."""
    import passivearm.motion.switching as sw
    from passivearm.control.law import measure_scales

    seen = []
    law = sw.coupling_law_kernel

    def spy(*args):
        seen.append(args[8])
        return law(*args)

    monkeypatch.setattr(sw, "coupling_law_kernel", spy)
    arm = paper_arm()
    ctl = SwitchingController(arm, (("y",), ("x",)), target=[0.05])
    ctl.measures(np.array([0.4, 1.2]))
    for js, coords in zip(ctl._jscales, ctl._coords, strict=True):
        assert js.flags.writeable
        np.testing.assert_array_equal(js, measure_scales(coords))
    ctl.compute(0.0, np.array([0.4, 1.2]), np.zeros(2), ctl.reset())
    assert seen and all(js.flags.writeable for js in seen)
