"""The PID outer loop: gains, memory and anti-windup."""

import numpy as np
import pytest

from passivearm.control import PIDGains, PIDMemory, pid_acceleration
from passivearm.errors import ConfigError


def test_critically_damped_places_a_triple_pole():
    g = PIDGains.critically_damped(7.0, 2)
    poles = np.roots([1, g.kv[0], g.kp[0], g.ki[0]])
    np.testing.assert_allclose(poles, -7.0, atol=1e-4)


def test_integral_memory_is_explicit_and_clamped():
    g = PIDGains(kp=[1.0], kv=[0.0], ki=[10.0], integral_limit=0.5)
    ref = (np.array([1.0]), np.zeros(1), np.zeros(1))
    mem = PIDMemory.zeros(1)
    ydd, mem = pid_acceleration(g, 0.0, ref, np.zeros(1), np.zeros(1), mem)
    assert mem.integral[0] == 0.0 and ydd[0] == 1.0
    for k in range(1, 200):
        ydd, mem = pid_acceleration(g, k * 0.01, ref, np.zeros(1), np.zeros(1), mem)
    assert g.ki[0] * mem.integral[0] == pytest.approx(0.5)  # clamped
    frozen, mem2 = pid_acceleration(g, 3.0, ref, np.zeros(1), np.zeros(1), mem, saturated=True)
    assert mem2.integral[0] == mem.integral[0]


def test_bad_gains():
    with pytest.raises(ConfigError, match="kp"):
        PIDGains(kp=[-1.0], kv=[1.0], ki=[0.0])
    with pytest.raises(ConfigError, match="omega"):
        PIDGains.critically_damped(0.0)
