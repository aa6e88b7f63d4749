"""The null basis (e1, e2, e3, e∞, e0): exact cases, a round trip, and clifford as the oracle."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import cga
from cga.basis import NULL_BASIS, from_null_basis, to_null_basis

clifford = pytest.importorskip("clifford")

FINITE = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


def test_points_planes_and_spheres_read_as_in_the_formulation():
    x = np.array([1.0, -2.0, 0.5])
    # x_c = x + 1/2 |x|^2 e∞ + e0
    np.testing.assert_allclose(to_null_basis(cga.up(x)), [1.0, -2.0, 0.5, 2.625, 1.0])
    # a plane n + d e∞ has no e0 part; a sphere c + 1/2 (|c|^2 - r^2) e∞ + e0
    np.testing.assert_allclose(
        to_null_basis(cga.plane(np.array([0.0, 0.0, 1.0]), 3.0)), [0, 0, 1, 3, 0], atol=1e-15
    )
    s = to_null_basis(cga.sphere(x, 2.0))
    np.testing.assert_allclose(s, [1.0, -2.0, 0.5, 0.5 * (5.25 - 4.0), 1.0], atol=1e-14)
    assert NULL_BASIS == ("e1", "e2", "e3", "einf", "e0")


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, (3, 5), elements=FINITE))
def test_round_trip(coefficients):
    mv = from_null_basis(coefficients)
    np.testing.assert_allclose(to_null_basis(mv), coefficients, rtol=1e-12, atol=1e-9)
    assert np.all(cga.grade(mv, 1) == mv)


def test_null_vectors_against_clifford():
    layout, blades = clifford.Cl(4, 1)
    einf = blades["e4"] + blades["e5"]
    e0 = 0.5 * (blades["e5"] - blades["e4"])
    assert (einf * einf).value[0] == 0 and (e0 * e0).value[0] == 0
    assert (einf | e0).value[0] == -1
    names = ["" if n == "1" else n for n in cga.BLADES]
    perm = np.array([layout.names.index(n) for n in names])
    for k, vector in enumerate((blades["e1"], blades["e2"], blades["e3"], einf, e0)):
        unit = np.zeros(5)
        unit[k] = 1.0
        np.testing.assert_allclose(from_null_basis(unit), np.asarray(vector.value)[perm])


def test_shapes_are_checked():
    with pytest.raises(ValueError, match=r"\(\.\.\., 32\)"):
        to_null_basis(np.zeros(5))
    with pytest.raises(ValueError, match=r"\(\.\.\., 5\)"):
        from_null_basis(np.zeros(4))
