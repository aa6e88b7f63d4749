"""Oracle: cga against the clifford library's Cl(4,1), blade by blade by name."""

import numpy as np
import pytest

import cga

clifford = pytest.importorskip("clifford")


@pytest.fixture(scope="module")
def layout():
    lay, _ = clifford.Cl(4, 1)
    assert list(lay.sig) == [1, 1, 1, 1, -1]
    return lay


@pytest.fixture(scope="module")
def perm(layout):
    """perm[i]: the clifford index of cga blade i (clifford names the scalar '')."""
    names = ["" if n == "1" else n for n in cga.BLADES]
    return np.array([layout.names.index(n) for n in names])


@pytest.fixture(scope="module")
def samples():
    rng = np.random.default_rng(20240611)
    return rng.standard_normal((40, 32)), rng.standard_normal((40, 32))


def to_cl(layout, perm, a):
    value = np.zeros(32)
    value[perm] = a
    return layout.MultiVector(value=value)


def from_cl(perm, mv):
    return np.asarray(mv.value)[perm]


def test_blade_names_exist_in_clifford(layout, perm):
    assert sorted(perm.tolist()) == list(range(32))


@pytest.mark.parametrize("name", ["e12", "e135", "e2345", "e12345"])
def test_clifford_blade_names_mean_ascending_outer_products(layout, perm, name):
    """Both libraries name e_i ∧ e_j ∧ ... with ascending indices and no sign flip."""
    blades = layout.blades
    theirs = blades["e" + name[1]]
    ours = np.eye(32)[cga.BLADES.index("e" + name[1])]
    for digit in name[2:]:
        theirs = theirs ^ blades["e" + digit]
        ours = cga.op(ours, np.eye(32)[cga.BLADES.index("e" + digit)])
    np.testing.assert_array_equal(from_cl(perm, theirs), np.eye(32)[cga.BLADES.index(name)])
    np.testing.assert_array_equal(ours, np.eye(32)[cga.BLADES.index(name)])


@pytest.mark.parametrize(
    ("ours", "theirs"),
    [
        (cga.gp, lambda x, y: x * y),
        (cga.op, lambda x, y: x ^ y),
        (cga.lc, lambda x, y: x.lc(y)),  # not `|`: clifford's inner product drops scalars
    ],
    ids=["gp", "op", "lc"],
)
def test_binary_products_match_clifford(layout, perm, samples, ours, theirs):
    a, b = samples
    got = ours(a, b)
    for i in range(len(a)):
        want = from_cl(perm, theirs(to_cl(layout, perm, a[i]), to_cl(layout, perm, b[i])))
        np.testing.assert_allclose(got[i], want, rtol=1e-12, atol=1e-12)


def test_lc_of_scalar_matches_clifford_lc_not_pipe(layout, perm):
    s, v = np.zeros(32), np.zeros(32)
    s[0], v[1] = 2.0, 3.0
    want = from_cl(perm, to_cl(layout, perm, s).lc(to_cl(layout, perm, v)))
    assert cga.lc(s, v).tolist() == want.tolist()
    assert from_cl(perm, to_cl(layout, perm, s) | to_cl(layout, perm, v)).tolist() == [0.0] * 32


@pytest.mark.parametrize(
    ("ours", "theirs"),
    [(cga.reverse, lambda x: ~x), (cga.dual, lambda x: x * x.layout.pseudoScalar.inv())],
    ids=["reverse", "dual"],
)
def test_unary_operations_match_clifford(layout, perm, samples, ours, theirs):
    a, _ = samples
    got = ours(a)
    for i in range(len(a)):
        want = from_cl(perm, theirs(to_cl(layout, perm, a[i])))
        np.testing.assert_allclose(got[i], want, rtol=1e-12, atol=1e-12)


def test_dual_matches_clifford_dual_method(layout, perm, samples):
    a, _ = samples
    want = from_cl(perm, to_cl(layout, perm, a[0]).dual())
    np.testing.assert_allclose(cga.dual(a[0]), want, rtol=1e-12, atol=1e-12)


def test_up_matches_clifford_conformal_embedding(perm):
    from clifford import g3c

    x = np.array([0.3, -1.2, 2.5])
    want = g3c.up(x[0] * g3c.e1 + x[1] * g3c.e2 + x[2] * g3c.e3)
    assert list(g3c.layout.names) == list(clifford.Cl(4, 1)[0].names)
    np.testing.assert_allclose(cga.up(x), np.asarray(want.value)[perm], rtol=1e-15, atol=1e-15)
