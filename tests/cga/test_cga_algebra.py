import numpy as np
import pytest
from cga_strategies import basis, multivectors, scalar
from hypothesis import given, settings

import cga

EINF = basis("e4") + basis("e5")
E0 = 0.5 * (basis("e5") - basis("e4"))
I5 = basis("e12345")


def test_blades_order_and_names():
    assert len(cga.BLADES) == 32
    assert cga.BLADES[:7] == ("1", "e1", "e2", "e3", "e4", "e5", "e12")
    assert cga.BLADES[15] == "e45" and cga.BLADES[16] == "e123"
    assert cga.BLADES[26:] == ("e1234", "e1235", "e1245", "e1345", "e2345", "e12345")


@pytest.mark.parametrize(
    ("name", "square"), [("e1", 1), ("e2", 1), ("e3", 1), ("e4", 1), ("e5", -1)]
)
def test_basis_vectors_square_to_metric(name, square):
    assert cga.gp(basis(name), basis(name)).tolist() == (square * basis("1")).tolist()


def test_null_basis():
    assert np.array_equal(cga.gp(EINF, EINF), np.zeros(32))
    assert np.array_equal(cga.gp(E0, E0), np.zeros(32))
    assert scalar(cga.lc(EINF, E0)) == -1.0
    # e∞ e0 = -1 + e∞ ∧ e0, with e∞ ∧ e0 = e45.
    assert cga.gp(EINF, E0).tolist() == (-basis("1") + basis("e45")).tolist()


def test_exact_blade_products():
    assert cga.gp(basis("e1"), basis("e2")).tolist() == basis("e12").tolist()
    assert cga.gp(basis("e2"), basis("e1")).tolist() == (-basis("e12")).tolist()
    assert cga.gp(basis("e12"), basis("e12")).tolist() == (-basis("1")).tolist()
    assert cga.gp(basis("e15"), basis("e15")).tolist() == basis("1").tolist()
    assert cga.gp(I5, I5).tolist() == (-basis("1")).tolist()
    assert cga.gp(basis("e13"), basis("e35")).tolist() == basis("e15").tolist()


def test_outer_and_contraction_small_cases():
    assert cga.op(basis("e1"), basis("e1")).tolist() == [0.0] * 32
    assert cga.op(basis("e12"), basis("e3")).tolist() == basis("e123").tolist()
    assert cga.lc(basis("e1"), basis("e12")).tolist() == basis("e2").tolist()
    assert cga.lc(basis("e2"), basis("e12")).tolist() == (-basis("e1")).tolist()
    assert cga.lc(basis("e12"), basis("e1")).tolist() == [0.0] * 32
    # Scalars contract onto everything (unlike clifford's `|`).
    assert cga.lc(2.0 * basis("1"), basis("e34")).tolist() == (2.0 * basis("e34")).tolist()


def test_reverse_dual_grade_small_cases():
    r = cga.reverse(np.ones(32))
    signs = {0: 1, 1: 1, 2: -1, 3: -1, 4: 1, 5: 1}
    for i, name in enumerate(cga.BLADES):
        k = 0 if name == "1" else len(name) - 1
        assert r[i] == signs[k]
    assert cga.dual(basis("e1")).tolist() == (-basis("e2345")).tolist()  # e1 (-e12345)
    assert cga.dual(basis("e12345")).tolist() == basis("1").tolist()
    assert cga.grade(np.arange(32.0), 1).tolist() == [0, 1, 2, 3, 4, 5] + [0] * 26


def test_broadcasting():
    a = np.random.default_rng(0).standard_normal((4, 1, 32))
    b = np.random.default_rng(1).standard_normal((3, 32))
    out = cga.gp(a, b)
    assert out.shape == (4, 3, 32)
    np.testing.assert_allclose(out[2, 1], cga.gp(a[2, 0], b[1]), rtol=0, atol=0)


@settings(max_examples=60, deadline=None)
@given(multivectors, multivectors, multivectors)
def test_gp_associative(a, b, c):
    left = cga.gp(cga.gp(a, b), c)
    right = cga.gp(a, cga.gp(b, c))
    np.testing.assert_allclose(left, right, atol=1e-9 * (1 + np.abs(left).max()))


@settings(max_examples=40, deadline=None)
@given(multivectors, multivectors, multivectors)
def test_op_associative_and_gp_distributive(a, b, c):
    np.testing.assert_allclose(cga.op(cga.op(a, b), c), cga.op(a, cga.op(b, c)), atol=1e-9 * 1e3)
    np.testing.assert_allclose(cga.gp(a, b + c), cga.gp(a, b) + cga.gp(a, c), atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(multivectors, multivectors)
def test_reverse_of_product_and_dual_inverse(a, b):
    np.testing.assert_allclose(
        cga.reverse(cga.gp(a, b)), cga.gp(cga.reverse(b), cga.reverse(a)), atol=1e-10
    )
    # (A I⁻¹) I = A and grades sum back to A.
    np.testing.assert_allclose(cga.gp(cga.dual(a), I5), a, atol=1e-12)
    np.testing.assert_allclose(sum(cga.grade(a, k) for k in range(6)), a, atol=0)


@pytest.mark.parametrize("func", [cga.gp, cga.op, cga.lc])
def test_products_reject_bad_input_naming_argument(func):
    with pytest.raises(ValueError, match=r"^a must have shape"):
        func(np.zeros(31), np.zeros(32))
    with pytest.raises(ValueError, match=r"^b must be finite"):
        func(np.zeros(32), np.full(32, np.nan))


def test_unary_reject_bad_input():
    with pytest.raises(ValueError, match=r"^a must have shape"):
        cga.reverse(np.zeros((2, 5)))
    with pytest.raises(ValueError, match=r"^a must be finite"):
        cga.dual(np.full(32, np.inf))
    with pytest.raises(ValueError, match="k must be an integer grade"):
        cga.grade(np.zeros(32), 6)
