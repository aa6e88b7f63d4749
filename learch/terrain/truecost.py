"""The hidden true cost of the synthetic expert: what makes terrain hard for a wheeled robot.

The expert of :mod:`learch.demonstrations.expert` plans on this cost; no feature space reads it
(features come from :mod:`learch.terrain.annotate`, the true cost straight from the physical
:class:`learch.terrain.cells.CellStats` of the world). Per cell, with ``θ`` the slope of the cell's
best-fit ground plane (rad), ``h_r`` the highest rock surface above the ground (m), ``a_r`` the
fraction of the cell covered by rock, ``ρ_v`` the vegetation density in [0, 1] and ``h_v`` its
density-weighted height (m)::

    C = 1 + w_s (θ / θ_max)^2                      slope: 0 on flat ground, w_s at the limit
          + w_r a_r min(h_r / h_ref, h_cap)        rubble: cover times (capped) relative height
          + w_v ρ_v min(h_v / v_ref, v_cap)        vegetation: density times (capped) height

    C = inf  where  θ > θ_max  or  h_r > h_max     too steep to climb, or a rock too tall to pass

So flat open ground costs exactly 1 (per metre), every term is continuous and monotone in its
physical quantity, and costs stay within ``[1, 1 + w_s + w_r h_cap + w_v v_cap]`` on passable
cells. Units: the cost is dimensionless per metre of travel; the planner multiplies it by the
step length in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from learch.errors import InputError
from learch.terrain.cells import CellStats, cell_stats
from learch.world.world import World

__all__ = ["TrueCostConfig", "cost_from_stats", "true_cost"]


@dataclass(frozen=True)
class TrueCostConfig:
    """Weights and limits of the true cost; see the module docstring for the formula."""

    max_slope: float = math.radians(30.0)
    """θ_max: cells whose ground plane is steeper are impassable, rad (30 degrees)."""
    slope_weight: float = 4.0
    """w_s: cost added at the slope limit, growing as (θ / θ_max)^2."""
    rock_weight: float = 4.0
    """w_r: cost added by a cell fully covered with rocks of height ``rock_height_ref``."""
    rock_height_ref: float = 0.5
    """h_ref: rock height that counts as 1 in the rubble term, m."""
    rock_height_cap: float = 2.0
    """h_cap: largest relative rock height the rubble term uses (dimensionless)."""
    max_rock_height: float = 1.0
    """h_max: a cell with a rock surface higher than this is impassable, m."""
    veg_weight: float = 3.0
    """w_v: cost added by fully dense vegetation of height ``veg_height_ref``."""
    veg_height_ref: float = 1.0
    """v_ref: vegetation height that counts as 1 in the vegetation term, m."""
    veg_height_cap: float = 3.0
    """v_cap: largest relative vegetation height the vegetation term uses (dimensionless)."""

    def __post_init__(self) -> None:
        if not 0.0 < self.max_slope < math.pi / 2:
            raise InputError(f"max_slope must lie in (0, pi/2) rad, got {self.max_slope!r}")
        for name in ("slope_weight", "rock_weight", "veg_weight"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"{name} must be a finite number >= 0, got {value!r}")
        for name in (
            "rock_height_ref",
            "rock_height_cap",
            "max_rock_height",
            "veg_height_ref",
            "veg_height_cap",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a finite number > 0, got {value!r}")

    @property
    def max_cost(self) -> float:
        """The largest finite cost the formula can give."""
        return (
            1.0
            + self.slope_weight
            + self.rock_weight * self.rock_height_cap
            + self.veg_weight * self.veg_height_cap
        )


def cost_from_stats(stats: CellStats, config: TrueCostConfig | None = None) -> np.ndarray:
    """The true cost of every cell from its physical statistics.

    Parameters
    ----------
    stats : CellStats
        Uses ``slope`` (rad), ``rock_height_max`` (m), ``rock_cover``, ``veg_density`` and
        ``veg_height`` (m), all ``(R, C)``.
    config : TrueCostConfig, optional
        Weights and limits; the defaults when None.

    Returns
    -------
    (R, C) float64
        Cost per metre, >= 1 on passable cells, ``inf`` on impassable ones.
    """
    cfg = TrueCostConfig() if config is None else config
    slope = np.asarray(stats.slope, dtype=np.float64)
    rock_h = np.asarray(stats.rock_height_max, dtype=np.float64)
    cost = 1.0 + cfg.slope_weight * (slope / cfg.max_slope) ** 2
    cost += (
        cfg.rock_weight
        * np.asarray(stats.rock_cover, dtype=np.float64)
        * np.minimum(rock_h / cfg.rock_height_ref, cfg.rock_height_cap)
    )
    cost += (
        cfg.veg_weight
        * np.asarray(stats.veg_density, dtype=np.float64)
        * np.minimum(np.asarray(stats.veg_height) / cfg.veg_height_ref, cfg.veg_height_cap)
    )
    blocked = (slope > cfg.max_slope) | (rock_h > cfg.max_rock_height) | ~np.isfinite(cost)
    cost[blocked] = np.inf
    return cost


def true_cost(
    world: World, cell_size: float = 4.0, config: TrueCostConfig | None = None
) -> np.ndarray:
    """The hidden true cost of ``world`` on cells of ``cell_size`` metres.

    Parameters
    ----------
    world : World
    cell_size : float
        Cell edge, metres; a whole multiple of the world resolution that divides the map.
    config : TrueCostConfig, optional

    Returns
    -------
    (R, C) float64
        Cost per metre of travel, exactly 1 on flat bare ground, ``inf`` where impassable.

    Examples
    --------
    >>> w = World(elevation=np.zeros((16, 16)), resolution=0.5)
    >>> true_cost(w, cell_size=4.0).tolist()
    [[1.0, 1.0], [1.0, 1.0]]
    """
    return cost_from_stats(cell_stats(world, cell_size), config)
