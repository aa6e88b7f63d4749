import numpy as np
import pytest
from cga_strategies import points
from hypothesis import given, settings
from hypothesis import strategies as st

import cga

unit_angles = st.floats(-2 * np.pi, 2 * np.pi, width=64)


def test_translator_small_case():
    T = cga.translator([2.0, 0.0, 0.0])
    # T = 1 - ½ t e∞ = 1 - e14 - e15.
    want = np.zeros(32)
    want[0], want[cga.BLADES.index("e14")], want[cga.BLADES.index("e15")] = 1.0, -1.0, -1.0
    assert T.tolist() == want.tolist()


def test_rotor_quarter_turns_are_right_handed():
    R = cga.rotor([0.0, 0.0, 1.0], np.pi / 2)
    np.testing.assert_allclose(cga.down(cga.apply(R, cga.up([1.0, 0, 0]))), [0, 1, 0], atol=1e-15)
    R = cga.rotor([1.0, 0.0, 0.0], np.pi / 2)
    np.testing.assert_allclose(cga.down(cga.apply(R, cga.up([0, 1.0, 0]))), [0, 0, 1], atol=1e-15)
    R = cga.rotor([0.0, 2.0, 0.0], np.pi / 2)
    np.testing.assert_allclose(cga.down(cga.apply(R, cga.up([0, 0, 1.0]))), [1, 0, 0], atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(points, points)
def test_translators_move_points(x, t):
    X = cga.apply(cga.translator(t), cga.up(x))
    np.testing.assert_allclose(X, cga.up(x + t), atol=1e-9 * (1 + np.abs(x + t).max()) ** 2)


@settings(max_examples=60, deadline=None)
@given(points, points, points, unit_angles)
def test_rotors_preserve_distances(x, y, axis, angle):
    if np.linalg.norm(axis) < 1e-6:
        axis = np.array([0.0, 0.0, 1.0])
    R = cga.rotor(axis, angle)
    np.testing.assert_allclose(cga.gp(R, cga.reverse(R)), np.eye(32)[0], atol=1e-12)
    X, Y = cga.down(cga.apply(R, cga.up(np.stack([x, y]))))
    d = np.linalg.norm(x - y)
    assert np.linalg.norm(X - Y) == pytest.approx(d, rel=1e-9, abs=1e-9)
    # The axis is fixed, and the origin stays put.
    np.testing.assert_allclose(cga.down(cga.apply(R, cga.up(axis))), axis, atol=1e-9 * 100)
    np.testing.assert_allclose(cga.down(cga.apply(R, cga.up(np.zeros(3)))), 0.0, atol=1e-12)


def test_versors_act_on_entities_and_broadcast():
    T = cga.translator(np.array([[0.0, 0.0, 1.0], [2.0, 0.0, 0.0]]))
    s = cga.apply(T, cga.sphere([0.0, 0.0, 0.0], 3.0))
    c, r = cga.sphere_params(s)
    np.testing.assert_allclose(c, [[0, 0, 1], [2, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(r, 3.0)
    R = cga.rotor([0.0, 0.0, 1.0], np.array([0.0, np.pi]))
    assert R.shape == (2, 32)


def test_versors_reject_bad_input():
    with pytest.raises(ValueError, match=r"^t must have shape"):
        cga.translator([1.0, 2.0])
    with pytest.raises(ValueError, match=r"^axis must be nonzero"):
        cga.rotor([0.0, 0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match=r"^angle must be finite"):
        cga.rotor([0.0, 0.0, 1.0], np.nan)
    with pytest.raises(ValueError, match=r"^X must have shape"):
        cga.apply(np.eye(32)[0], np.zeros(5))
