"""The grade-aware kernels against the exact full-multivector products."""

import numpy as np
import pytest
from cga_strategies import vectors5
from hypothesis import given, settings
from hypothesis import strategies as st

import cga
from cga import graded


def full(v):
    return graded.to_multivector(v, 1)


@pytest.fixture(scope="module", params=[7, 20000], ids=["small", "chunked"])
def vecs(request):
    # 7 items take the small-batch path; 20000 the chunked one, across chunk seams.
    return np.random.default_rng(7).standard_normal((5, request.param, 5))


def test_vector_gp_matches_gp(vecs):
    a, b = vecs[0], vecs[1]
    s, B = graded.vector_gp(a, b)
    want = cga.gp(full(a), full(b))
    np.testing.assert_allclose(s, want[:, 0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(B, want[:, 6:16], rtol=0, atol=1e-13)
    np.testing.assert_array_equal(cga.grade(want, 1), 0.0)


@pytest.mark.parametrize("k", [2, 3, 4, 5])
def test_wedge_matches_op_chain(vecs, k):
    want = full(vecs[0])
    for v in vecs[1:k]:
        want = cga.op(want, full(v))
    got = graded.wedge(*vecs[:k])
    np.testing.assert_allclose(graded.to_multivector(got, k), want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("k", range(6))
def test_dual_compact_matches_dual(k):
    part = np.random.default_rng(k).standard_normal((3, graded.WIDTHS[k]))
    want = graded.from_multivector(cga.dual(graded.to_multivector(part, k)), 5 - k)
    np.testing.assert_array_equal(graded.dual_compact(part, k), want)


def test_embed_and_inner_match_full():
    x = np.random.default_rng(3).standard_normal((4, 6, 3))
    np.testing.assert_array_equal(full(graded.embed(x)), cga.up(x))
    a, b = graded.embed(x), graded.embed(x[::-1])
    np.testing.assert_allclose(
        graded.vector_inner(a, b), cga.lc(full(a), full(b))[..., 0], rtol=1e-13, atol=1e-13
    )
    np.testing.assert_allclose(graded.project(3.0 * a), x, rtol=1e-13, atol=1e-13)


@settings(max_examples=50, deadline=None)
@given(vectors5, vectors5)
def test_vector_gp_is_inner_plus_wedge(a, b):
    s, B = graded.vector_gp(a, b)
    assert s == pytest.approx(float(graded.vector_inner(a, b)), abs=1e-10)
    np.testing.assert_allclose(B, graded.wedge(a, b), atol=1e-12)
    np.testing.assert_allclose(graded.wedge(a, b), -graded.wedge(b, a), atol=0)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 3), st.integers(1, 4))
def test_kernels_broadcast(n, m):
    rng = np.random.default_rng(n * 10 + m)
    a, b = rng.standard_normal((n, 1, 5)), rng.standard_normal((m, 5))
    s, B = graded.vector_gp(a, b)
    assert s.shape == (n, m) and B.shape == (n, m, 10)
    np.testing.assert_allclose(B[n - 1, m - 1], graded.wedge(a[n - 1, 0], b[m - 1]), atol=0)


def test_kernels_reject_bad_shapes():
    with pytest.raises(ValueError, match=r"^b must have shape"):
        graded.vector_gp(np.zeros(5), np.zeros(4))
    with pytest.raises(ValueError, match="wedge takes 2 to 5 vectors"):
        graded.wedge(np.zeros(5))
    with pytest.raises(ValueError, match=r"^vectors\[2\] must have shape"):
        graded.wedge(np.zeros(5), np.zeros(5), np.zeros(3))
    with pytest.raises(ValueError, match=r"^x must have shape"):
        graded.embed(np.zeros((2, 2)))
