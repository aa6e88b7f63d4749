"""Feature spaces over annotated maps: hybrid H and geometric SG (CGA entities).

Three spaces, all computed for the whole ``(R, C)`` grid at once (see ``docs/features.md``):

- ``"hybrid"``: the paper's H, ``(vegetation density, rubble 0/1, slope rad)``.
- ``"geometric"``: the cell's terrain as three CGA entities built with :mod:`cga` in the
  cell-local frame (origin at the cell centre and mean ground height): the ground plane
  ``pi = n + d e_inf`` (4 coefficients on e1, e2, e3, e_inf) and the vegetation and rubble
  spheres ``s = c + 1/2 (|c|^2 - r^2) e_inf + e0`` (5 coefficients each on e1, e2, e3, e_inf,
  e0), 14 in all. An absent sphere is the point at the local origin, ``e0``.
- ``"geometric5"``: the paper's single entity of 5 coefficients per cell, on (e1, e2, e3, e_inf,
  e0): the cell's *dominant* entity, chosen per cell in this order: the ground plane where the
  slope is at least :data:`DOMINANT_SLOPE` (e0 coefficient 0), else the rubble sphere where
  rubble is coded, else the vegetation sphere where the density is at least
  :data:`DOMINANT_VEGETATION`, else the ground plane.

Raw coefficients are in metres (the e_inf ones in square metres), between about -5 and 15 for
4 m cells, with standard deviations of 0.1 to 0.5 (measured ranges in ``docs/features.md``);
before an MLP sees them, :class:`Normalizer` standardises each one with the mean and
standard deviation of the *training* cells, and passes constant coefficients through as 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

import cga
from cga.basis import NULL_BASIS, from_null_basis, to_null_basis
from learch.checks import check_finite, shown
from learch.errors import InputError
from learch.names import FEATURE_SPACES
from learch.terrain.annotate import Annotations

DOMINANT_SLOPE = float(np.radians(20.0))
"""Slope (rad) from which the ground plane is a cell's ``geometric5`` entity."""
DOMINANT_VEGETATION = 0.25
"""Vegetation density from which the vegetation sphere is a cell's ``geometric5`` entity."""

_VECTOR5 = NULL_BASIS
_NAMES = {
    "hybrid": ("vegetation_density", "rubble", "slope"),
    "geometric5": tuple(f"entity_{b}" for b in _VECTOR5),
    "geometric": (
        *(f"plane_{b}" for b in _VECTOR5[:4]),
        *(f"vegetation_{b}" for b in _VECTOR5),
        *(f"rubble_{b}" for b in _VECTOR5),
    ),
}


def _check_space(space: str) -> str:
    if space not in FEATURE_SPACES:
        raise InputError(f"space must be one of {', '.join(FEATURE_SPACES)}, got {space!r}")
    return space


def feature_names(space: str) -> tuple[str, ...]:
    """Names of the features of ``space``, in column order.

    Examples
    --------
    >>> feature_names("hybrid")
    ('vegetation_density', 'rubble', 'slope')
    """
    return _NAMES[_check_space(space)]


def n_features(space: str) -> int:
    """Number of features of ``space``: 3, 5 or 14.

    Examples
    --------
    >>> [n_features(s) for s in FEATURE_SPACES]
    [3, 5, 14]
    """
    return len(feature_names(space))


def entities(annotations: Annotations) -> dict[str, np.ndarray]:
    """The cells' CGA entities, ``(R, C, 32)`` each: ``plane``, ``vegetation``, ``rubble``.

    Built with :func:`cga.plane` and :func:`cga.sphere` from the annotated parameters, in the
    cell-local frames.
    """
    a = annotations
    return {
        "plane": cga.plane(a.plane_normal, a.plane_d),
        "vegetation": cga.sphere(a.veg_center, a.veg_radius),
        "rubble": cga.sphere(a.rubble_center, a.rubble_radius),
    }


def compute_features(annotations: Annotations, space: str) -> np.ndarray:
    """Raw (unnormalised) features of every cell.

    Parameters
    ----------
    annotations : Annotations
    space : str
        One of :data:`FEATURE_SPACES`.

    Returns
    -------
    (R, C, F) float64
        ``F = n_features(space)``; columns as :func:`feature_names`.

    Examples
    --------
    >>> from learch.terrain.annotate import annotate
    >>> from learch.world.world import World
    >>> a = annotate(World(elevation=np.zeros((8, 8))), cell_size=2.0)
    >>> compute_features(a, "hybrid")[0, 0].tolist()
    [0.0, 0.0, 0.0]
    >>> compute_features(a, "geometric5")[0, 0].tolist()    # flat ground: the plane e3
    [0.0, 0.0, 1.0, 0.0, 0.0]
    """
    _check_space(space)
    if not isinstance(annotations, Annotations):
        raise InputError(f"annotations must be Annotations, got {type(annotations).__name__}")
    a = annotations
    if space == "hybrid":
        return np.stack([a.vegetation, a.rubble, a.slope], axis=-1).astype(np.float64)
    ent = {name: to_null_basis(mv) for name, mv in entities(a).items()}
    if space == "geometric":
        return np.concatenate([ent["plane"][..., :4], ent["vegetation"], ent["rubble"]], axis=-1)
    choice = np.where(
        a.slope >= DOMINANT_SLOPE,
        0,
        np.where(a.rubble > 0, 2, np.where(a.vegetation >= DOMINANT_VEGETATION, 1, 0)),
    )
    stacked = np.stack([ent["plane"], ent["vegetation"], ent["rubble"]], axis=-2)
    return np.take_along_axis(stacked, choice[..., None, None], axis=-2)[..., 0, :]


def feature_entities(features: np.ndarray, space: str) -> dict[str, np.ndarray]:
    """Rebuild the ``(..., 32)`` entities from geometric features (raw, not normalised).

    ``geometric`` gives ``plane``, ``vegetation`` and ``rubble``; ``geometric5`` gives ``entity``.
    """
    _check_space(space)
    f = np.asarray(features, dtype=np.float64)
    if space == "hybrid" or f.shape[-1] != n_features(space):
        raise InputError(f"features of shape {f.shape} are not {space!r} geometric features")
    if space == "geometric5":
        return {"entity": from_null_basis(f)}
    plane = np.concatenate([f[..., :4], np.zeros_like(f[..., :1])], axis=-1)
    return {
        "plane": from_null_basis(plane),
        "vegetation": from_null_basis(f[..., 4:9]),
        "rubble": from_null_basis(f[..., 9:14]),
    }


@dataclass(frozen=True)
class Normalizer:
    """Per-feature standardisation ``(x - mean) / scale``, fitted on training cells only."""

    mean: tuple[float, ...]
    """Mean of each feature over the training cells."""
    scale: tuple[float, ...]
    """Standard deviation of each feature (1 where the feature is constant)."""
    space: str | None = None
    """Feature space the statistics belong to, if known."""

    def __post_init__(self) -> None:
        for name in ("mean", "scale"):
            value = getattr(self, name)
            if isinstance(value, str | bytes | dict) or not hasattr(value, "__len__"):
                raise InputError(
                    f"Normalizer: {name} must be a list of numbers, got {shown(value)}"
                )
        try:
            mean = tuple(check_finite(v, "Normalizer: mean") for v in self.mean)
            scale = tuple(check_finite(v, "Normalizer: scale") for v in self.scale)
        except InputError as exc:
            raise InputError(f"{exc}; mean must be finite and scale finite and > 0") from None
        if len(mean) != len(scale) or not mean:
            raise InputError(f"Normalizer: mean has {len(mean)} values, scale {len(scale)}")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(scale)) and min(scale) > 0):
            raise InputError("Normalizer: mean must be finite and scale finite and > 0")
        if self.space is not None and n_features(self.space) != len(mean):
            raise InputError(
                f"Normalizer: space {self.space!r} has {n_features(self.space)} features, "
                f"got {len(mean)}"
            )
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "scale", scale)

    @classmethod
    def fit(cls, features: Sequence[np.ndarray], space: str | None = None) -> Normalizer:
        """Fit on a list of ``(..., F)`` training feature arrays (cells of training worlds).

        Examples
        --------
        >>> n = Normalizer.fit([np.array([[0.0, 5.0], [2.0, 5.0]])])
        >>> n.mean, n.scale
        ((1.0, 5.0), (1.0, 1.0))
        """
        if isinstance(features, np.ndarray):
            features = [features]
        if not features:
            raise InputError("Normalizer.fit needs at least one feature array")
        width = np.asarray(features[0]).shape[-1]
        if any(np.asarray(f).shape[-1] != width for f in features):
            raise InputError("Normalizer.fit: feature arrays differ in their number of features")
        rows = [np.asarray(f, dtype=np.float64).reshape(-1, width) for f in features]
        data = np.concatenate(rows)
        if not data.size or not np.all(np.isfinite(data)):
            raise InputError("Normalizer.fit: features must be finite and non-empty")
        mean = data.mean(axis=0)
        std = data.std(axis=0)
        constant = std <= 1e-9 * np.maximum(1.0, np.abs(mean))
        return cls(tuple(mean), tuple(np.where(constant, 1.0, std)), space)

    def apply(self, features: np.ndarray) -> np.ndarray:
        """Standardise ``(..., F)`` features; returns float64 of the same shape."""
        f = np.asarray(features, dtype=np.float64)
        if f.shape[-1] != len(self.mean):
            raise InputError(
                f"Normalizer expects {len(self.mean)} features, got an array of shape {f.shape}"
            )
        return (f - np.asarray(self.mean)) / np.asarray(self.scale)

    def to_dict(self) -> dict:
        """A JSON-safe dict; :meth:`from_dict` reads it back."""
        return {"space": self.space, "mean": list(self.mean), "scale": list(self.scale)}

    @classmethod
    def from_dict(cls, d: dict) -> Normalizer:
        """Read :meth:`to_dict` output; raises :class:`InputError` naming a missing field."""
        if not isinstance(d, dict):
            raise InputError(f"Normalizer: must be an object, got {type(d).__name__}")
        for key in ("mean", "scale"):
            if key not in d:
                raise InputError(f"Normalizer: field {key} missing")
        space = d.get("space")
        if space is not None and (not isinstance(space, str) or space not in FEATURE_SPACES):
            raise InputError(f"Normalizer: space must be one of {FEATURE_SPACES}, got {space!r}")
        return cls(d["mean"], d["scale"], space)
