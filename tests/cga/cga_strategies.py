"""Hypothesis strategies and helpers shared by the cga tests."""

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import cga

coefficient = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False, width=64)
multivectors = arrays(np.float64, (32,), elements=coefficient)
vectors5 = arrays(np.float64, (5,), elements=coefficient)
points = arrays(np.float64, (3,), elements=st.floats(-100.0, 100.0, width=64))


def basis(name: str) -> np.ndarray:
    """The full multivector of the basis blade ``name`` ("1", "e1", ..., "e12345")."""
    out = np.zeros(32)
    out[cga.BLADES.index(name)] = 1.0
    return out


def scalar(mv: np.ndarray) -> np.ndarray:
    """The scalar part of ``mv``."""
    return mv[..., 0]
