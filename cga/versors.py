"""Versors of G(4,1): translators, rotors and the sandwich product V X Ṽ."""

from __future__ import annotations

import numpy as np

from cga import _tables
from cga._checks import as_float_array, as_multivector
from cga.algebra import gp, reverse

_I = _tables.INDEX_OF_MASK
# Storage indices of t_i e_i4 and t_i e_i5 (i = 1, 2, 3): t e∞ = Σ t_i (e_i4 + e_i5).
_E_I4 = np.array([_I[(1 << i) | 0b01000] for i in range(3)])
_E_I5 = np.array([_I[(1 << i) | 0b10000] for i in range(3)])
# Storage indices of e23, e13, e12: the rotation bivector B = n1 e23 - n2 e13 + n3 e12.
_E23, _E13, _E12 = _I[0b110], _I[0b101], _I[0b011]


def translator(t: np.ndarray) -> np.ndarray:
    """Translator T = 1 - ½ t e∞, which moves points by ``t``.

    Parameters
    ----------
    t : (..., 3) float64
        Translations, metres.

    Returns
    -------
    (..., 32) float64
        Even versors (grades 0 and 2).

    Examples
    --------
    >>> import numpy as np, cga
    >>> X = cga.apply(cga.translator([1.0, 2.0, 3.0]), cga.up([0.0, 0.0, 0.0]))
    >>> np.round(cga.down(X), 12).tolist()
    [1.0, 2.0, 3.0]
    """
    shift = as_float_array(t, "t", last=3)
    out = np.zeros((*shift.shape[:-1], 32))
    out[..., 0] = 1.0
    out[..., _E_I4] = -0.5 * shift
    out[..., _E_I5] = -0.5 * shift
    return out


def rotor(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotor R = exp(-½ θ B) = cos(θ/2) - sin(θ/2) B, a right-handed turn about ``axis``.

    B = n I₃ = n1 e23 - n2 e13 + n3 e12 is the plane of rotation of the unit axis n.

    Parameters
    ----------
    axis : (..., 3) float64
        Rotation axes through the origin, any nonzero length.
    angle : (...) float64
        Angles, radians; broadcasts against ``axis[..., 0]``.

    Returns
    -------
    (..., 32) float64
        Even versors (grades 0 and 2), R R̃ = 1.

    Examples
    --------
    >>> import numpy as np, cga
    >>> X = cga.apply(cga.rotor([0, 0, 1.0], np.pi / 2), cga.up([1.0, 0, 0]))
    >>> np.round(cga.down(X), 12).tolist()
    [0.0, 1.0, 0.0]
    """
    n = as_float_array(axis, "axis", last=3)
    theta = as_float_array(angle, "angle")
    length = np.linalg.norm(n, axis=-1)
    if np.any(length == 0):
        raise ValueError("axis must be nonzero, got a zero vector")
    n = n / length[..., None]
    shape = np.broadcast_shapes(n.shape[:-1], theta.shape)
    half_sin = np.broadcast_to(np.sin(0.5 * theta), shape)
    out = np.zeros((*shape, 32))
    out[..., 0] = np.cos(0.5 * theta)
    out[..., _E23] = -half_sin * n[..., 0]
    out[..., _E13] = half_sin * n[..., 1]
    out[..., _E12] = -half_sin * n[..., 2]
    return out


def apply(versor: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Sandwich product V X Ṽ.

    Parameters
    ----------
    versor : (..., 32) float64
        Versors V (for example products of :func:`translator` and :func:`rotor`).
    X : (..., 32) float64
        Multivectors to transform; leading axes broadcast with ``versor``.

    Returns
    -------
    (..., 32) float64

    Examples
    --------
    >>> import numpy as np, cga
    >>> s = cga.apply(cga.translator([0, 0, 5.0]), cga.sphere([0, 0, 0], 1.0))
    >>> np.round(cga.sphere_params(s)[0], 12).tolist()
    [0.0, 0.0, 5.0]
    """
    v = as_multivector(versor, "versor")
    return gp(gp(v, as_multivector(X, "X")), reverse(v))
