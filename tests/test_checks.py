"""passivearm._checks at the API boundary: the fast path for small native float64 vectors
refuses what the full checks refuse and returns what they return."""

import numpy as np
import pytest

from passivearm._checks import check_reference_output, real_array
from passivearm.errors import InputError, NonFiniteError


@pytest.mark.parametrize("value", [np.array([1.0, np.nan]), np.array([np.inf, 0.0]),
                                   np.array([-np.inf]), np.full(16, np.nan)])
def test_a_non_finite_small_vector_is_refused(value):
    with pytest.raises(NonFiniteError, match="v is not finite"):
        real_array("v", value, value.shape)
    assert real_array("v", value, value.shape, finite=False) is value  # allowed when asked


def test_the_fast_path_returns_what_the_full_checks_return():
    for value in (np.array([0.5, -2.0]), np.zeros(0), np.array([1e308, 1e308]),
                  np.arange(16.0), np.arange(40.0)):
        out = real_array("v", value, value.shape)
        assert out is value  # native float64 of the right shape: the array itself
    big = np.array([1e308, 1e308])  # finite entries whose sum overflows: still finite
    assert real_array("v", big, (2,))[0] == 1e308
    for other, shape in ((np.array([1.0, 2.0], ">f8"), (2,)), ([1.0, 2.0], (2,)),
                         (np.array([1, 2]), (2,)), (np.array([[1.0, 2.0]]), (1, 2))):
        out = real_array("v", other, shape)
        assert out.dtype == np.float64 and out.shape == shape
        np.testing.assert_array_equal(out.ravel(), [1.0, 2.0])
    with pytest.raises(InputError, match="shape"):
        real_array("v", np.zeros(3), (2,))
    with pytest.raises(InputError):
        real_array("v", np.array([1.0 + 1j]), (1,))


def test_reference_output_checks_each_part():
    y, yd, ydd = check_reference_output((np.array([0.1]), np.zeros(1), 0.0), 1, 0.5)
    assert ydd.shape == (1,) and y[0] == 0.1
    with pytest.raises(NonFiniteError, match="yd_d at t=0.5"):
        check_reference_output((np.array([0.1]), np.array([np.nan]), np.zeros(1)), 1, 0.5)
    with pytest.raises(InputError):
        check_reference_output((np.array([0.1]), np.zeros(1)), 1, 0.5)
