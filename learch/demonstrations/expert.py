"""The synthetic expert: demonstrations planned on the hidden true cost, optionally human-like.

:func:`generate_demos` samples start/goal pairs on traversable cells of a world, far enough
apart that the path must cross terrain, and plans them on
:func:`learch.terrain.truecost.true_cost` with :func:`learch.planning.planner.plan_many`.
Without noise its paths are exact optima under the true cost. With :class:`ExpertNoise` it
imitates a person, all seeded:

1. *Boltzmann-noisy choices* by perturb-and-MAP: the expert plans on the true cost times
   ``exp(σ G)``, with ``G`` a smooth unit-variance Gaussian field, so that routes of nearly equal
   cost are picked at random, and clearly worse ones rarely;
2. *small detours*: with some probability the path goes through a waypoint beside the middle of
   the optimal route;
3. *smoothing*: the polyline is resampled along its length and smoothed with a Gaussian kernel,
   as a walked track is; a smoothed track that would cut into an impassable cell is kept unsmoothed.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from learch.checks import MAX_DEMOS, check_count, check_finite
from learch.demonstrations.tracks import Demo
from learch.errors import InputError, NoPathError
from learch.grid import check_cell_size, inside
from learch.planning.paths import cells_to_polyline, polyline_to_cells
from learch.planning.planner import plan, plan_many
from learch.terrain.cells import cell_stats
from learch.terrain.truecost import (
    CalibratedTruth,
    Truth,
    calibrated_truth,
    cost_from_stats,
    truth_named,
)
from learch.world.world import World

__all__ = ["ExpertNoise", "generate_demos"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ExpertNoise:
    """Human-like imperfection of the synthetic expert (module docstring, steps 1-3)."""

    cost_noise: float = 0.3
    """σ of the log-normal cost perturbation (0 disables step 1)."""
    correlation_m: float = 12.0
    """Correlation length (Gaussian σ) of the perturbation field, metres."""
    detour_prob: float = 0.3
    """Probability that a demonstration goes through a detour waypoint (0 disables step 2)."""
    detour_m: float = 16.0
    """Largest sideways offset of the detour waypoint from the route's middle, metres."""
    smoothing_m: float = 3.0
    """Gaussian σ of the track smoothing along its length, metres (0 disables step 3)."""

    def __post_init__(self) -> None:
        for name in ("cost_noise", "detour_m", "smoothing_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"ExpertNoise.{name} must be a finite number >= 0, got {value!r}")
        if not (np.isfinite(self.correlation_m) and self.correlation_m > 0):
            raise InputError(f"ExpertNoise.correlation_m must be > 0 m, got {self.correlation_m!r}")
        if not 0.0 <= self.detour_prob <= 1.0:
            raise InputError(
                f"ExpertNoise.detour_prob must lie in [0, 1], got {self.detour_prob!r}"
            )


def _sample_pairs(
    passable: np.ndarray,
    n: int,
    h: float,
    min_sep: float,
    rng: np.random.Generator,
    wid: str,
    ends: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` start/goal cells on one connected traversable region, ``>= min_sep`` m apart,
    among the cells of ``ends`` (every passable cell when None)."""
    # The planner takes a diagonal step only beside two passable cells, so its connected
    # regions are the 4-connected ones.
    labels, _ = ndimage.label(passable)
    flat = labels.ravel()
    cells = np.flatnonzero(flat if ends is None else flat * np.asarray(ends).ravel())
    if cells.size < 2:
        raise InputError(f"world {wid!r}: fewer than two traversable cells")
    cols = passable.shape[1]
    rr, cc = cells // cols, cells % cols
    starts, goals = np.zeros((n, 2), np.int64), np.zeros((n, 2), np.int64)
    for i in range(n):
        for _ in range(100):
            s = cells[rng.integers(cells.size)]
            far = (flat[cells] == flat[s]) & (
                np.hypot(rr - s // cols, cc - s % cols) * h >= min_sep
            )
            if far.any():
                g = rng.choice(cells[far])
                starts[i], goals[i] = (s // cols, s % cols), (g // cols, g % cols)
                break
        else:
            raise InputError(
                f"world {wid!r}: no two connected traversable cells lie >= {min_sep:g} m apart; "
                f"lower min_separation_m (the map is {passable.shape[1] * h:g} x "
                f"{passable.shape[0] * h:g} m)"
            )
    return starts, goals


def _noisy_cost(cost: np.ndarray, noise: ExpertNoise, h: float, rng) -> np.ndarray:
    if noise.cost_noise == 0:
        return cost
    field = ndimage.gaussian_filter(
        rng.standard_normal(cost.shape), noise.correlation_m / h, mode="reflect"
    )
    field /= max(field.std(), 1e-12)
    return cost * np.exp(noise.cost_noise * field)


def _detour(cost, start, goal, route, noise: ExpertNoise, h: float, rng) -> np.ndarray:
    """The route through a random waypoint beside its middle, or the route itself."""
    if noise.detour_m == 0 or rng.random() >= noise.detour_prob or len(route) < 3:
        return route
    mid = route[len(route) // 2].astype(np.float64)
    along = (goal - start).astype(np.float64)
    side = np.array([-along[1], along[0]]) / max(np.hypot(*along), 1e-12)
    via = np.rint(mid + side * rng.uniform(-noise.detour_m, noise.detour_m) / h).astype(np.int64)
    if not inside(via, cost.shape):
        return route
    if not np.isfinite(cost[via[0], via[1]]):
        return route
    try:
        first, _ = plan(cost, start, via, h)
        second, _ = plan(cost, via, goal, h)
    except NoPathError:  # the waypoint sits in a pocket cut off from start or goal
        return route
    return np.concatenate([first, second[1:]])


def _smooth(xy: np.ndarray, cost: np.ndarray, sigma_m: float, h: float, origin) -> np.ndarray:
    """Gaussian-smoothed track, resampled every h/2 m; the input if it would enter inf cost."""
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.r_[0.0, np.cumsum(seg)]
    if sigma_m == 0 or s[-1] == 0:
        return xy
    t = np.linspace(0.0, s[-1], max(int(np.ceil(s[-1] / (0.5 * h))), 1) + 1)
    dense = np.column_stack([np.interp(t, s, xy[:, 0]), np.interp(t, s, xy[:, 1])])
    smooth = ndimage.gaussian_filter1d(dense, sigma_m / (t[1] - t[0]), axis=0, mode="nearest")
    smooth[0], smooth[-1] = xy[0], xy[-1]
    cells = polyline_to_cells(smooth, h, origin, cost.shape)
    if not np.all(np.isfinite(cost[cells[:, 0], cells[:, 1]])):
        return xy
    return smooth


def _truth_and_ends(world: World, h: float, truth) -> tuple[np.ndarray, np.ndarray | None]:
    """The true cost, and where a demonstration may start or end: under the calibrated truth,
    passable cells whose centre the robot can stand on (the 2 x 2 samples about it free of
    hazards), so that it is never set down on a rock or a ravine wall; None under the hand-set
    truth (every passable cell, as before)."""
    model = truth_named(truth)
    if not isinstance(model, CalibratedTruth):
        return cost_from_stats(cell_stats(world, h), model), None
    found = calibrated_truth(world, h, model)
    k = round(h / world.resolution)
    lo = (k - 1) // 2
    free = ~found.sample_blocked
    rows, cols = found.cost.shape
    centre = free.reshape(rows, k, cols, k)[:, lo : k - lo, :, lo : k - lo].all(axis=(1, 3))
    return found.cost, centre


def generate_demos(
    world: World,
    n: int,
    seed: int | np.random.Generator,
    cell_size: float = 4.0,
    *,
    noise: ExpertNoise | None = None,
    min_separation_m: float = 100.0,
    truth: str | Truth | None = None,
) -> list[Demo]:
    """Demonstrations of the synthetic expert on ``world``.

    Parameters
    ----------
    world : World
    n : int
        Number of demonstrations, in ``[0, MAX_DEMOS]`` (:data:`learch.checks.MAX_DEMOS`).
    seed : int or numpy.random.Generator
        All randomness (pairs and noise); the same seed gives the same demonstrations.
    cell_size : float
        The expert's grid, metres (see :func:`learch.terrain.truecost.true_cost`).
    noise : ExpertNoise, optional
        Human-like imperfection; None plans exact optima of the true cost.
    min_separation_m : float
        Least straight-line distance between start and goal cell centres, metres.
    truth : str, TrueCostConfig or CalibratedTruth, optional
        The true cost the expert plans on (:func:`learch.terrain.truecost.true_cost`); None
        for the calibrated one. Under it, starts and goals are cells whose centre the robot can
        stand on.

    Returns
    -------
    list of Demo
        ``xy`` are cell centres of the optimal path (noise-free) or the noisy, smoothed track.
    """
    n = check_count(n, "n", MAX_DEMOS, minimum=0)
    h = check_cell_size(cell_size)
    min_separation_m = check_finite(min_separation_m, "min_separation_m", low=0.0)
    rng = np.random.default_rng(seed)
    cost, ends = _truth_and_ends(world, h, truth)
    starts, goals = _sample_pairs(
        np.isfinite(cost), n, h, min_separation_m, rng, world.world_id, ends
    )
    if noise is None:
        routes = [cells for cells, _ in plan_many(cost, starts, goals, h)]
        xys = [cells_to_polyline(cells, h, world.origin) for cells in routes]
    else:
        xys = []
        for s, g in zip(starts, goals, strict=True):
            noisy = _noisy_cost(cost, noise, h, rng)
            route, _ = plan(noisy, s, g, h)
            route = _detour(noisy, s, g, route, noise, h, rng)
            xy = cells_to_polyline(route, h, world.origin)
            xys.append(_smooth(xy, cost, noise.smoothing_m, h, world.origin))
    return [
        Demo(world.world_id, xy, tuple(s.tolist()), tuple(g.tolist()))
        for xy, s, g in zip(xys, starts, goals, strict=True)
    ]
