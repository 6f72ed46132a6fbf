import numpy as np
import pytest

from urbanexp.platform.geometry import ccw, heading, headings, signed_turn, unit, wrap_angle


def test_angles_wrap_and_sweep():
    assert wrap_angle(1.5 * np.pi) == pytest.approx(-0.5 * np.pi)
    assert np.allclose(wrap_angle(np.array([0.1, -2.5 * np.pi])), [0.1, -0.5 * np.pi])
    assert ccw(-0.5 * np.pi) == pytest.approx(1.5 * np.pi)


def test_headings_and_unit_vectors_invert_each_other():
    for angle in (0.0, 2.0, -2.5):
        assert heading(unit(angle)) == pytest.approx(angle)
    assert np.allclose(headings(np.array([[1.0, 0.0], [0.0, -1.0]])), [0.0, -0.5 * np.pi])
    assert signed_turn(unit(0.0), unit(0.5)) == pytest.approx(0.5)
    assert signed_turn(unit(0.5), unit(0.0)) == pytest.approx(-0.5)
