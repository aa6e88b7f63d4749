"""The compiled hole filling of the sensed ground raster against the convolution version it
replaced (kept here as the oracle): the same values to the last bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from learch.terrain.sensed import _fill


def _convolution_fill(raster: np.ndarray) -> np.ndarray:
    """The first version: two whole-raster convolutions per ring."""
    out = raster.copy()
    kernel = np.ones((3, 3))
    while True:
        known = np.isfinite(out)
        if known.all() or not known.any():
            return np.where(known, out, 0.0)
        total = ndimage.convolve(np.where(known, out, 0.0), kernel, mode="nearest")
        count = ndimage.convolve(known.astype(np.float64), kernel, mode="nearest")
        ring = ~known & (count > 0)
        out[ring] = total[ring] / count[ring]


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 40),
    st.integers(1, 40),
    st.floats(0.0, 1.0),
    st.integers(0, 2**32 - 1),
    st.booleans(),
)
def test_the_same_values_as_the_convolutions(rows, cols, empty, seed, hole):
    rng = np.random.default_rng(seed)
    raster = rng.normal(size=(rows, cols)) * 50.0
    missing = rng.random((rows, cols)) < empty
    if hole:
        r, c = rng.integers(0, rows), rng.integers(0, cols)
        missing[r : r + rng.integers(1, 30), c : c + rng.integers(1, 30)] = True
    raster[missing] = np.nan
    before = raster.copy()
    got = _fill(raster)
    assert np.array_equal(got, _convolution_fill(before))
    assert np.array_equal(raster, before, equal_nan=True)  # a copy: the input is left alone
    assert np.isfinite(got).all()


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_all_missing_gives_zeros_and_one_known_pixel_spreads(value):
    raster = np.full((5, 7), value)
    assert np.array_equal(_fill(raster), np.zeros((5, 7)))
    raster[2, 3] = 1.5
    assert np.array_equal(_fill(raster), np.full((5, 7), 1.5))
