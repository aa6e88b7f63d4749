"""Least-squares CGA fits of spheres and planes to point sets, batched over leading axes.

The best IPNS entity s through points x_i minimises Σ (X_i · s)² subject to s² = 1
(Hildenbrand & Hitzer 2008; Dorst 2014 shows that it is the Pratt fit). On the coordinates
s = (s1, s2, s3, s∞, s0) each point gives X_i · s = w_iᵀ s with w_i = (x_i, -1, -½|x_i|²),
so the fit is the generalised 5 x 5 eigenproblem B s = λ G s with B = Σ w_i w_iᵀ and
G = I₃ ⊕ [[0, -1], [-1, 0]]; the residual is λ, and the answer is the eigenvector of the
smallest positive λ. Fixing s0 = 0 gives the plane fit, which is exactly PCA.

How it is solved, for blocks of 4096 cells at once (every step is vectorised over the cells of
a block; blocking only keeps the temporaries cache-sized):

1. The points of each cell are centred on their centroid and scaled to unit RMS radius; the
   fit is similarity-invariant, and this makes B well conditioned.
2. B = L Lᵀ (Cholesky, with a ridge of 1e-13 tr B so that an exact fit, where B is singular,
   stays solvable; it moves the answer by about that relative amount, over the spectral gap).
   L⁻¹ comes from a forward substitution vectorised over the batch.
3. With y = Lᵀ s the pencil becomes the symmetric C y = μ y, C = L⁻¹ G L⁻ᵀ and μ = 1/λ. By
   Sylvester's law C has G's inertia (four μ > 0, one μ < 0), so the smallest positive λ is
   the largest μ, the last eigenvector of ``np.linalg.eigh``; s = L⁻ᵀ y.
4. s is mapped back to the original frame, scaled to s² = 1 and signed so that s0 >= 0
   (points inside a sphere then have X · s > 0).
"""

from __future__ import annotations

import numpy as np

from cga._checks import as_float_array

_RIDGE = 1e-13
_CELLS = 4096  # point sets per block: the temporaries of a block stay cache-sized


def _point_sets(points: object, name: str, minimum: int) -> np.ndarray:
    array = as_float_array(points, name)
    if array.ndim < 2 or array.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., K, 3), got shape {array.shape}")
    if array.shape[-2] < minimum:
        raise ValueError(
            f"{name} must hold K >= {minimum} points per set, got K = {array.shape[-2]}"
        )
    return array


def _lower_inverse(lower: np.ndarray) -> np.ndarray:
    """Inverse of lower-triangular ``(..., n, n)`` matrices by forward substitution.

    Vectorised over the batch (one numpy call per entry): far faster than a LAPACK call per
    matrix for millions of 5 x 5 factors.
    """
    n = lower.shape[-1]
    out = np.zeros_like(lower)
    diag = 1.0 / np.diagonal(lower, axis1=-2, axis2=-1)
    for i in range(n):
        out[..., i, i] = diag[..., i]
        for j in range(i):
            dot = np.einsum("...k,...k->...", lower[..., i, j:i], out[..., j:i, j])
            out[..., i, j] = -dot * diag[..., i]
    return out


def _vector(e123: np.ndarray, s_inf: np.ndarray, s_0: np.ndarray) -> np.ndarray:
    """Full multivectors from (s1, s2, s3), s∞ and s0: e4 = s∞ - s0/2, e5 = s∞ + s0/2."""
    out = np.zeros((*e123.shape[:-1], 32))
    out[..., 1:4] = e123
    out[..., 4] = s_inf - 0.5 * s_0
    out[..., 5] = s_inf + 0.5 * s_0
    return out


def fit_sphere(points: np.ndarray) -> np.ndarray:
    """Least-squares IPNS sphere of each point set (the CGA / Pratt fit).

    Parameters
    ----------
    points : (..., K, 3) float64
        K >= 4 points per set, metres; leading axes are batch axes.

    Returns
    -------
    (..., 32) float64
        IPNS vectors s with s² = 1 and e0 coefficient s0 >= 0; read them with
        :func:`cga.sphere_params`. Nearly planar sets give s0 ≈ 0: the fit degrades
        gracefully into a plane, which :func:`cga.plane_params` reads. Degenerate sets (all
        points equal, or collinear) have no unique fit; they get some finite plane through
        the points.

    Raises
    ------
    ValueError
        If the last axis is not 3, K < 4, or a value is not finite.

    Examples
    --------
    >>> import numpy as np, cga
    >>> pts = np.array([1.0, 2.0, 3.0]) + 2.0 * np.vstack([np.eye(3), -np.eye(3)])
    >>> center, radius = cga.sphere_params(cga.fit_sphere(pts))
    >>> np.round(center, 9).tolist(), float(np.round(radius, 9))
    ([1.0, 2.0, 3.0], 2.0)
    """
    pts = _point_sets(points, "points", 4)
    flat = pts.reshape(-1, *pts.shape[-2:])
    out = np.empty((flat.shape[0], 32))
    for s in range(0, flat.shape[0], _CELLS):
        out[s : s + _CELLS] = _fit_sphere_block(flat[s : s + _CELLS])
    return out.reshape(*pts.shape[:-2], 32)


def _fit_sphere_block(pts: np.ndarray) -> np.ndarray:
    """:func:`fit_sphere` of ``(n, K, 3)`` point sets: steps 1-4 of the module docstring."""
    n, k = pts.shape[:2]
    centroid = pts.mean(axis=1)
    y = pts - centroid[:, None, :]
    q = np.einsum("nki,nki->nk", y, y)
    scale = np.sqrt(q.mean(axis=1))
    scale = np.where(scale > 0, scale, 1.0)
    y /= scale[:, None, None]
    q /= (scale * scale)[:, None]
    # B = Σ w wᵀ with w = (y, -1, -½|y|²), from the moments of y (Σ y is 0 up to rounding).
    b = np.empty((n, 5, 5))
    b[:, :3, :3] = np.matmul(y.transpose(0, 2, 1), y)
    b[:, :3, 3] = b[:, 3, :3] = -y.sum(axis=1)
    b[:, :3, 4] = b[:, 4, :3] = -0.5 * np.einsum("nk,nki->ni", q, y)
    b[:, 3, 3] = k
    b[:, 3, 4] = b[:, 4, 3] = 0.5 * q.sum(axis=1)
    b[:, 4, 4] = 0.25 * np.einsum("nk,nk->n", q, q)
    b += (_RIDGE * np.trace(b, axis1=1, axis2=2))[:, None, None] * np.eye(5)
    l_inv = _lower_inverse(np.linalg.cholesky(b))
    l_inv_g = l_inv[:, :, [0, 1, 2, 4, 3]]  # L⁻¹ G: G swaps the e∞, e0 columns and negates
    l_inv_g[:, :, 3:] *= -1.0
    _, eigvecs = np.linalg.eigh(np.matmul(l_inv_g, l_inv.transpose(0, 2, 1)))
    s = np.einsum("nji,nj->ni", l_inv, eigvecs[:, :, -1])  # s = L⁻ᵀ y, sᵀ G s = μ > 0
    v, s_inf, s_0 = s[:, :3], s[:, 3], s[:, 4]
    # Undo y = (x - centroid) / scale (docs/cga.md, "Fits"); s'² = scale² s².
    v_x = scale[:, None] * v + s_0[:, None] * centroid
    s_inf_x = (
        scale**2 * s_inf
        + scale * np.einsum("ni,ni->n", centroid, v)
        + 0.5 * np.einsum("ni,ni->n", centroid, centroid) * s_0
    )
    norm2 = np.einsum("ni,ni->n", v_x, v_x) - 2.0 * s_inf_x * s_0
    factor = np.where(s_0 < 0, -1.0, 1.0) / np.sqrt(norm2)
    return _vector(v_x * factor[:, None], s_inf_x * factor, s_0 * factor)


def fit_plane(points: np.ndarray) -> np.ndarray:
    """Least-squares IPNS plane of each point set (the s0 = 0 CGA fit, which is PCA).

    Parameters
    ----------
    points : (..., K, 3) float64
        K >= 3 points per set, metres; leading axes are batch axes.

    Returns
    -------
    (..., 32) float64
        IPNS planes n + d e∞ with |n| = 1 (so π² = 1), n oriented to +z (ties: +y, then +x);
        read them with :func:`cga.plane_params`. Degenerate sets (all points equal, or
        collinear) get some finite plane through the points.

    Raises
    ------
    ValueError
        If the last axis is not 3, K < 3, or a value is not finite.

    Examples
    --------
    >>> import numpy as np, cga
    >>> pts = np.array([[0, 0, 1.0], [1, 0, 1.0], [0, 1, 1.0], [1, 1, 1.0]])
    >>> n, d = cga.plane_params(cga.fit_plane(pts))
    >>> np.round(n, 12).tolist(), float(np.round(d, 12))
    ([0.0, 0.0, 1.0], 1.0)
    """
    pts = _point_sets(points, "points", 3)
    centroid = pts.mean(axis=-2)
    centred = pts - centroid[..., None, :]
    return _pca_plane(np.matmul(np.swapaxes(centred, -1, -2), centred), centroid)


def fit_plane_groups(points: np.ndarray, group: np.ndarray, n: int) -> np.ndarray:
    """:func:`fit_plane` of each group of a labelled point set, all groups in one pass.

    The same PCA as :func:`fit_plane`, from per-group sums instead of a batch of equal-sized
    sets, so groups of any sizes cost one eigendecomposition call between them. It agrees with
    :func:`fit_plane` of each group's points up to rounding (the sums run in another order).

    Parameters
    ----------
    points : (N, 3) float64
        Metres.
    group : (N,) int in [0, n)
        The group of each point.
    n : int
        Number of groups.

    Returns
    -------
    (n, 32) float64
        The IPNS planes, as :func:`fit_plane`; zeros for a group of fewer than 3 points.

    Raises
    ------
    ValueError
        If ``points`` is not (N, 3) and finite, ``group`` is not N labels in [0, n), or ``n`` is
        not a whole number >= 0.

    Examples
    --------
    >>> import numpy as np, cga
    >>> pts = np.array([[0, 0, 1.0], [1, 0, 1.0], [0, 1, 1.0], [5, 5, 5.0]])
    >>> planes = cga.fit_plane_groups(pts, np.array([0, 0, 0, 1]), 2)
    >>> float(np.round(cga.plane_params(planes[0])[1], 12)), bool(planes[1].any())
    (1.0, False)
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise ValueError(f"n must be a number of groups >= 0, got {n!r}")
    pts = as_float_array(points, "points")
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got shape {pts.shape}")
    group = np.asarray(group)
    if group.shape != (len(pts),) or not np.issubdtype(group.dtype, np.integer):
        raise ValueError(f"group must hold one integer label per point, got {group.shape}")
    if len(group) and not (group.min() >= 0 and group.max() < n):
        raise ValueError(f"group labels must lie in [0, {n}), got [{group.min()}, {group.max()}]")
    count = np.bincount(group, minlength=n).astype(np.float64)
    centroid = (
        np.column_stack([np.bincount(group, weights=pts[:, i], minlength=n) for i in range(3)])
        / np.maximum(count, 1.0)[:, None]
    )
    centred = pts - centroid[group]
    scatter = np.empty((n, 3, 3))
    for i in range(3):
        for j in range(i, 3):
            w = np.bincount(group, weights=centred[:, i] * centred[:, j], minlength=n)
            scatter[:, i, j] = scatter[:, j, i] = w
    out = np.zeros((n, 32))
    fitted = count >= 3
    out[fitted] = _pca_plane(scatter[fitted], centroid[fitted])
    return out


def _pca_plane(scatter: np.ndarray, centroid: np.ndarray) -> np.ndarray:
    """IPNS planes from the scatter matrices (..., 3, 3) and centroids (..., 3) of point sets."""
    _, vectors = np.linalg.eigh(scatter)
    n = vectors[..., :, 0]
    # Orient: first nonzero of (n_z, n_y, n_x) positive.
    key = np.where(n[..., 2] != 0, n[..., 2], np.where(n[..., 1] != 0, n[..., 1], n[..., 0]))
    n = n * np.where(key < 0, -1.0, 1.0)[..., None]
    d = np.einsum("...i,...i->...", n, centroid)
    return _vector(n, d, np.zeros_like(d))
