"""Input validation for the public functions of :mod:`cga` (plain ``ValueError``)."""

from __future__ import annotations

import numpy as np


def as_float_array(
    value: object, name: str, last: int | None = None, finite: bool = True
) -> np.ndarray:
    """``value`` as a float64 array, checked for a last axis of length ``last`` and for NaN/inf.

    ``finite=False`` skips the NaN/inf check, for callers whose compiled kernel flags it.

    Raises
    ------
    ValueError
        Naming ``name`` when the last axis is wrong or a value is not finite.
    """
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be a float array, got {type(value).__name__}") from err
    if last is not None and (array.ndim == 0 or array.shape[-1] != last):
        raise ValueError(f"{name} must have shape (..., {last}), got shape {array.shape}")
    if not finite:
        return array
    # One cheap reduction finds NaN/inf; only then look closer (a finite sum can overflow).
    total = np.add.reduce(array, axis=None) if array.size else 0.0
    if not np.isfinite(total) and not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite, got NaN or inf")
    return array


def as_multivector(value: object, name: str) -> np.ndarray:
    """``value`` as a checked ``(..., 32)`` float64 multivector array."""
    return as_float_array(value, name, last=32)


def check_grade(k: object, name: str = "k") -> int:
    """``k`` as an int grade in 0..5."""
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k <= 5:
        raise ValueError(f"{name} must be an integer grade in 0..5, got {k!r}")
    return int(k)
