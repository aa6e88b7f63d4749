"""The compiled kernels against term-by-term numpy references, bit for bit.

The references evaluate the same programs one numpy call per term, in program order (the
evaluation the kernels replaced), so every kernel must round exactly as they do.
"""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import cga
from cga import _codegen, _kernels, _tables, graded

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False, width=64)


def batches(width):
    return st.integers(0, 40).flatmap(lambda n: arrays(np.float64, (n, width), elements=finite))


def run_program(program, x, y):
    """``program`` on rows ``x`` (n_left, M) and ``y`` (n_right, M), term by term."""
    out = np.empty((len(program), x.shape[1]))
    for k, terms in program:
        i, j, first = terms[0]
        acc = x[i] * y[j]
        for i, j, sign in terms[1:]:
            acc = acc + x[i] * y[j] if sign == first else acc - x[i] * y[j]
        out[k] = -acc if first < 0 else acc
    return out


def reference_embed(x):
    x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
    half = np.square(x) @ np.full(3, 0.5)
    return np.column_stack([x, half - 0.5, half + 0.5])


def reference_wedge(rows):
    blade = rows[0]
    for r, v in enumerate(rows[1:], start=1):
        blade = run_program(_codegen.WEDGE[r], blade, v)
    return blade


def reference_sphere_through(*points):
    blade = reference_wedge([reference_embed(p).T for p in points])
    source, sign = _tables.dual_permutation()
    vec, start = _tables.GRADE_SLICES[1], _tables.GRADE_SLICES[4].start
    out = np.zeros((blade.shape[1], 32))
    out[:, vec] = (blade[source[vec] - start] * sign[vec][:, None]).T
    return out


def test_kernels_module_is_the_generator_output():
    assert Path(_kernels.__file__).read_text() == _codegen.source()


@settings(max_examples=60, deadline=None)
@given(batches(3))
def test_embed_and_up_equal_reference(x):
    want = reference_embed(x)
    np.testing.assert_array_equal(graded.embed(x), want)
    full = np.zeros((len(x), 32))
    full[:, 1:6] = want
    np.testing.assert_array_equal(cga.up(x), full)


@settings(max_examples=60, deadline=None)
@given(batches(5), batches(5))
def test_vector_gp_equals_reference(a, b):
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    s, B = graded.vector_gp(a, b)
    np.testing.assert_array_equal(s, run_program(_codegen.INNER, a.T, b.T)[0])
    np.testing.assert_array_equal(B, run_program(_codegen.WEDGE[1], a.T, b.T).T)


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 5), st.integers(0, 30), st.integers(0, 2**32 - 1))
def test_wedge_equals_reference(k, n, seed):
    v = np.random.default_rng(seed).uniform(-1e3, 1e3, (k, n, 5))
    np.testing.assert_array_equal(graded.wedge(*v), reference_wedge(list(v.transpose(0, 2, 1))).T)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 30), st.integers(0, 2**32 - 1))
def test_sphere_through_equals_reference(n, seed):
    p = np.random.default_rng(seed).uniform(-100, 100, (4, n, 3))
    np.testing.assert_array_equal(cga.sphere_through(*p), reference_sphere_through(*p))


def test_edge_layouts_and_dtypes():
    rng = np.random.default_rng(11)
    wide = rng.standard_normal((50, 7))
    strided = wide[::3, 1:7:2]  # neither row nor column contiguous
    fortran = np.asfortranarray(wide[:, :3])
    for x in (strided, fortran, strided.astype(np.float32), strided[:1], strided[:0]):
        np.testing.assert_array_equal(graded.embed(x), reference_embed(x))
        np.testing.assert_array_equal(cga.up(x)[:, 1:6], reference_embed(x))
    v = rng.standard_normal((3, 9, 10))[..., ::2]  # (3, 9, 5) strided views
    single = v[1].astype(np.float32)  # converted to float64, exactly
    s, B = graded.vector_gp(v[0], single)
    y = single.T.astype(np.float64)
    np.testing.assert_array_equal(s, run_program(_codegen.INNER, v[0].T, y)[0])
    np.testing.assert_array_equal(B, run_program(_codegen.WEDGE[1], v[0].T, y).T)
    w = rng.standard_normal((4, 9, 5))
    np.testing.assert_array_equal(  # strided, float32 and broadcast vectors
        graded.wedge(v[0], single, v[2], w[0, :1]),
        reference_wedge([v[0].T, y, v[2].T, np.broadcast_to(w[0, :1], (9, 5)).T]).T,
    )
    p = rng.standard_normal((4, 2, 3, 3))
    np.testing.assert_array_equal(  # broadcast (read-only, stride-0) inputs
        cga.sphere_through(p[0], p[1, :1], p[2, 0], [0.5, 0.0, 1.0]).reshape(-1, 32),
        reference_sphere_through(
            *(np.broadcast_to(q, (2, 3, 3)) for q in (p[0], p[1, :1], p[2, 0], [0.5, 0.0, 1.0]))
        ),
    )


def test_up_and_sphere_through_are_component_major():
    x = np.random.default_rng(2).standard_normal((4, 6, 3))
    X = cga.up(x)
    assert X.shape == (4, 6, 32) and X.dtype == np.float64
    assert np.moveaxis(X, -1, 0).flags.c_contiguous and not X.flags.c_contiguous
    want = graded.to_multivector(graded.embed(x), 1)
    np.testing.assert_array_equal(np.ascontiguousarray(X), want)
    s = cga.sphere_through(x[0], x[1], x[2], x[3])
    assert s.shape == (6, 32) and np.moveaxis(s, -1, 0).flags.c_contiguous
    assert cga.up([1.0, 2.0, 2.0]).shape == (32,)


def test_kernel_flags_name_the_non_finite_argument():
    ok = np.zeros((3, 3))
    bad = ok.copy()
    bad[1, 2] = np.inf
    with pytest.raises(ValueError, match=r"^x must be finite"):
        cga.up(bad)
    with pytest.raises(ValueError, match=r"^p3 must be finite"):
        cga.sphere_through(ok, ok, bad, bad)
    with pytest.raises(ValueError, match=r"^p1 must be finite"):  # before p2's shape
        cga.sphere_through(bad, np.zeros(2), ok, ok)
    with pytest.raises(ValueError, match=r"^p2 must have shape"):
        cga.sphere_through(ok, np.zeros(2), bad, ok)
    # A finite input whose ½|x|² overflows is not an error: the result holds inf, as before.
    with np.errstate(over="ignore"):
        assert np.isinf(cga.up(np.full(3, 1e200))[4])
