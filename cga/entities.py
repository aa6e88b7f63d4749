"""Conformal points and the entities of the paper's Table I, as full ``(..., 32)`` multivectors.

Every entity is returned in its IPNS (inner product null space) form: X lies on entity E iff
``X · E = 0``. The ``*_through`` constructors build the OPNS outer product of conformal points
(and e∞) with the grade-aware kernels of :mod:`cga.graded`, then take the dual ``A I⁻¹``;
their scale and sign follow the order of the points. :func:`sphere_params` and
:func:`plane_params` accept any scale.

:func:`up` and :func:`sphere_through` run one compiled kernel each (:mod:`cga._kernels`: the
embedding, and embedding, 4-point outer product and dual fused per item) and return their
vectors *component-major*: the ``(..., 32)`` result is a strided view of a ``(32, ...)``
buffer whose 27 non-vector rows are left to ``np.zeros`` and never written (fresh pages from
the OS, for large batches, cost nothing until read). Values are exactly those of the unfused
path; only the memory layout differs (``np.ascontiguousarray`` gives the item-major copy).

Coordinates used below: a vector's e∞ and e0 coefficients are ``s∞ = (s4 + s5) / 2`` and
``s0 = s5 - s4``, since e4 = e∞/2 - e0 and e5 = e∞/2 + e0.
"""

from __future__ import annotations

import math

import numpy as np

from cga import _kernels, graded
from cga._checks import as_float_array, as_multivector

_EINF = np.array([0.0, 0.0, 0.0, 1.0, 1.0])


def _vector_rows(shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """A zero ``(*shape, 32)`` multivector array stored component-major, and its vector rows.

    The coefficients live in a ``(32, M)`` buffer (``M = prod(shape)``), so a vector's five
    rows are one contiguous block and the 27 other rows are never written (fresh pages from
    ``np.zeros``, for large batches, cost nothing until they are read). Returns the
    ``(*shape, 32)`` view (strided, not C-contiguous) and the ``(M, 5)`` view of e1..e5 that a
    kernel fills.
    """
    buf = np.zeros((32, math.prod(shape)))
    return buf.T.reshape(*shape, 32), buf[1:6].T  # splitting the item axis: a view


def _shaped_points(names_values: tuple[tuple[str, object], ...]) -> list[np.ndarray]:
    """The ``(..., 3)`` float64 arrays of the named points, shapes checked in order.

    Finiteness is left to the kernel's flag (:func:`_check_finite`); on a bad shape every
    argument is checked in order, so the first bad one is named as the full check would.
    """
    try:
        return [as_float_array(v, name, last=3, finite=False) for name, v in names_values]
    except ValueError:
        for name, v in names_values:
            as_float_array(v, name, last=3)
        raise


def _check_finite(names: tuple[str, ...], arrays: list[np.ndarray]) -> None:
    """Name the first of ``arrays`` holding NaN or inf (after a kernel flagged a problem)."""
    for name, array in zip(names, arrays, strict=True):
        as_float_array(array, name, last=3)


def up(x: np.ndarray) -> np.ndarray:
    """Conformal points x_c = x + ½|x|² e∞ + e0.

    Parameters
    ----------
    x : (..., 3) float64
        Euclidean points, metres.

    Returns
    -------
    (..., 32) float64
        Null vectors (x_c² = 0, x_c · e∞ = -1), a component-major view (see above).

    Examples
    --------
    >>> import cga
    >>> X = cga.up([1.0, 2.0, 2.0])
    >>> X[1:6].tolist()  # e1, e2, e3, e4, e5
    [1.0, 2.0, 2.0, 4.0, 5.0]
    """
    (points,) = _shaped_points((("x", x),))
    out, rows = _vector_rows(points.shape[:-1])
    if not _kernels.embed(points.reshape(-1, 3), rows):
        _check_finite(("x",), [points])
    return out


def down(X: np.ndarray) -> np.ndarray:
    """Euclidean points of conformal vectors, normalised by ``-X · e∞``.

    Parameters
    ----------
    X : (..., 32) float64
        Conformal points of any scale (only the vector part is read).

    Returns
    -------
    (..., 3) float64
        Metres.

    Examples
    --------
    >>> import cga
    >>> cga.down(3.0 * cga.up([0.5, -1.0, 2.0])).tolist()
    [0.5, -1.0, 2.0]
    """
    array = as_multivector(X, "X")
    scale = array[..., 5] - array[..., 4]
    if np.any(scale == 0):
        raise ValueError("X must have X · e∞ != 0 (a point), got X · e∞ == 0")
    return array[..., 1:4] / scale[..., None]


def sphere(center: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """IPNS sphere s = c_c - ½ρ² e∞ (inside: x_c · s > 0; radius 0 gives the point).

    Parameters
    ----------
    center : (..., 3) float64
        Centres, metres.
    radius : (...) float64
        Radii >= 0, metres; broadcasts against ``center[..., 0]``.

    Returns
    -------
    (..., 32) float64

    Examples
    --------
    >>> import cga
    >>> s = cga.sphere([0.0, 0.0, 1.0], 2.0)
    >>> float(cga.lc(cga.up([0.0, 2.0, 1.0]), s)[0])
    0.0
    """
    c = as_float_array(center, "center", last=3)
    r = as_float_array(radius, "radius")
    if np.any(r < 0):
        raise ValueError(f"radius must be >= 0 m, got min {float(r.min())!r}")
    vec = graded.embed(c) - (0.5 * r * r)[..., None] * _EINF
    return graded.to_multivector(vec, 1)


def plane(normal: np.ndarray, d: np.ndarray) -> np.ndarray:
    """IPNS plane π = n + d e∞, with n = normal / |normal| (x_c · π = n · x - d).

    Parameters
    ----------
    normal : (..., 3) float64
        Plane normals, any nonzero length (normalised here).
    d : (...) float64
        Signed distance of the plane from the origin along the unit normal, metres.

    Returns
    -------
    (..., 32) float64

    Examples
    --------
    >>> import cga
    >>> p = cga.plane([0.0, 0.0, 2.0], 1.5)
    >>> float(cga.lc(cga.up([3.0, 4.0, 2.0]), p)[0])  # signed distance
    0.5
    """
    n = as_float_array(normal, "normal", last=3)
    dist = as_float_array(d, "d")
    length = np.linalg.norm(n, axis=-1)
    if np.any(length == 0):
        raise ValueError("normal must be nonzero, got a zero vector")
    vec = np.concatenate([n / length[..., None], np.zeros((*n.shape[:-1], 2))], axis=-1)
    vec = vec + dist[..., None] * _EINF
    return graded.to_multivector(vec, 1)


def _points(names_values: tuple[tuple[str, object], ...]) -> list[np.ndarray]:
    return [graded.embed(as_float_array(v, name, last=3)) for name, v in names_values]


def sphere_through(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray, p4: np.ndarray) -> np.ndarray:
    """IPNS sphere through four points: (x1 ∧ x2 ∧ x3 ∧ x4) I⁻¹ (the paper's eq. 18).

    Four coplanar points give a plane (e0 coefficient 0).

    Parameters
    ----------
    p1, p2, p3, p4 : (..., 3) float64
        Euclidean points, metres; leading axes broadcast.

    Returns
    -------
    (..., 32) float64
        A vector, a component-major view (see above); scale and sign follow the order of the
        points.

    Examples
    --------
    >>> import numpy as np, cga
    >>> s = cga.sphere_through([1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, 0, 1])
    >>> center, radius = cga.sphere_params(s)
    >>> (np.round(center, 12) + 0.0).tolist(), float(np.round(radius, 12))
    ([0.0, 0.0, 0.0], 1.0)
    """
    names = ("p1", "p2", "p3", "p4")
    points = _shaped_points(tuple(zip(names, (p1, p2, p3, p4), strict=True)))
    shape = np.broadcast_shapes(*(p.shape[:-1] for p in points))
    flat = [np.broadcast_to(p, (*shape, 3)).reshape(-1, 3) for p in points]
    out, rows = _vector_rows(shape)
    if not _kernels.sphere_through(*flat, rows):
        _check_finite(names, points)
    return out


def plane_through(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray) -> np.ndarray:
    """IPNS plane through three points: (x1 ∧ x2 ∧ x3 ∧ e∞) I⁻¹ (the paper's eq. 19).

    Parameters
    ----------
    p1, p2, p3 : (..., 3) float64
        Euclidean points, metres; leading axes broadcast.

    Returns
    -------
    (..., 32) float64
        The vector -(m + (m · p1) e∞) with m = (p2 - p1) × (p3 - p1): its normal points
        against the right-hand turn p1 -> p2 -> p3, and its scale is twice the triangle area.

    Examples
    --------
    >>> import numpy as np, cga
    >>> n, d = cga.plane_params(cga.plane_through([0, 0, 2], [1, 0, 2], [0, 1, 2]))
    >>> (n + 0.0).tolist(), float(d)
    ([0.0, 0.0, -1.0], -2.0)
    """
    xs = _points((("p1", p1), ("p2", p2), ("p3", p3)))
    return graded.to_multivector(graded.dual_compact(graded.wedge(*xs, _EINF), 4), 1)


def line_through(p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """IPNS line through two points: (x1 ∧ x2 ∧ e∞) I⁻¹, a bivector.

    Parameters
    ----------
    p1, p2 : (..., 3) float64
        Euclidean points, metres; leading axes broadcast.

    Returns
    -------
    (..., 32) float64
        Grade 2.

    Examples
    --------
    >>> import numpy as np, cga
    >>> L = cga.line_through([0, 0, 0], [1, 0, 0])
    >>> bool(np.allclose(cga.lc(cga.up([5.0, 0, 0]), L), 0))
    True
    """
    xs = _points((("p1", p1), ("p2", p2)))
    return graded.to_multivector(graded.dual_compact(graded.wedge(*xs, _EINF), 3), 2)


def circle_through(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray) -> np.ndarray:
    """IPNS circle through three points: (x1 ∧ x2 ∧ x3) I⁻¹, a bivector.

    Parameters
    ----------
    p1, p2, p3 : (..., 3) float64
        Euclidean points, metres; leading axes broadcast.

    Returns
    -------
    (..., 32) float64
        Grade 2.

    Examples
    --------
    >>> import numpy as np, cga
    >>> z = cga.circle_through([1, 0, 0], [0, 1, 0], [-1, 0, 0])
    >>> bool(np.allclose(cga.lc(cga.up([0, -1.0, 0]), z), 0))
    True
    """
    xs = _points((("p1", p1), ("p2", p2), ("p3", p3)))
    return graded.to_multivector(graded.dual_compact(graded.wedge(*xs), 3), 2)


def point_pair(p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """IPNS point pair: (x1 ∧ x2) I⁻¹, a trivector.

    Parameters
    ----------
    p1, p2 : (..., 3) float64
        Euclidean points, metres; leading axes broadcast.

    Returns
    -------
    (..., 32) float64
        Grade 3.

    Examples
    --------
    >>> import numpy as np, cga
    >>> P = cga.point_pair([0, 0, 0], [1, 2, 3])
    >>> bool(np.allclose(cga.lc(cga.up([1.0, 2, 3]), P), 0))
    True
    """
    xs = _points((("p1", p1), ("p2", p2)))
    return graded.to_multivector(graded.dual_compact(graded.wedge(*xs), 2), 3)


def sphere_params(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and radius of IPNS spheres of any scale.

    The centre is s₁..₃ / s0 and ρ² = |c|² - 2 s∞ / s0 = s² / (s · e∞)². An imaginary sphere
    (s² < 0) gets a negative radius -√(-ρ²); a plane (s0 = 0) gives inf or NaN.

    Parameters
    ----------
    s : (..., 32) float64
        Spheres (only the vector part is read).

    Returns
    -------
    center : (..., 3) float64
        Metres.
    radius : (...) float64
        Metres.

    Examples
    --------
    >>> import cga
    >>> c, r = cga.sphere_params(-2.0 * cga.sphere([1.0, 2.0, 3.0], 0.5))
    >>> c.tolist(), float(r)
    ([1.0, 2.0, 3.0], 0.5)
    """
    array = as_multivector(s, "s")
    s_inf = 0.5 * (array[..., 4] + array[..., 5])
    s_0 = array[..., 5] - array[..., 4]
    with np.errstate(divide="ignore", invalid="ignore"):
        center = array[..., 1:4] / s_0[..., None]
        rho2 = np.einsum("...i,...i->...", center, center) - 2.0 * s_inf / s_0
    return center, np.sign(rho2) * np.sqrt(np.abs(rho2))


def plane_params(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normal and distance of IPNS planes of any scale: p ∝ n + d e∞.

    Parameters
    ----------
    p : (..., 32) float64
        Planes (only e1..e3 and the e∞ coefficient are read).

    Returns
    -------
    normal : (..., 3) float64
        Unit normals.
    d : (...) float64
        Signed distance from the origin along ``normal``, metres.

    Examples
    --------
    >>> import cga
    >>> n, d = cga.plane_params(3.0 * cga.plane([0.0, 2.0, 0.0], 1.5))
    >>> n.tolist(), float(d)
    ([0.0, 1.0, 0.0], 1.5)
    """
    array = as_multivector(p, "p")
    length = np.linalg.norm(array[..., 1:4], axis=-1)
    if np.any(length == 0):
        raise ValueError("p must have a nonzero Euclidean part (a plane), got zero e1..e3")
    return array[..., 1:4] / length[..., None], 0.5 * (array[..., 4] + array[..., 5]) / length
