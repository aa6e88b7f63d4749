"""The hidden true cost of the synthetic expert: what makes terrain hard for the robot.

The expert of :mod:`learch.demonstrations.expert` plans on a true cost; no feature space reads it
(features come from :mod:`learch.terrain.annotate`, the true cost straight from the physical
world). Four truths are available by name (:data:`learch.names.TRUTHS`).

**calibrated** (the default) is the robot's expected time to cross a metre of the cell, relative
to flat open ground, from what :mod:`learch.terrain.calibration` measured in physics. It is
decided at the scale of the robot, the world's 0.5 m samples, not only the 4 m plane fit:

1. A sample is a *hazard* where the ground's slope there (central differences, about the
   robot's length) exceeds the slope the robot passes at every heading (the least of its climb,
   descent and cross limits), where a rock's surface is taller than the tallest rock it drives
   over, or where the vegetation resistance
   (:func:`learch.terrain.vegetation.vegetation_resistance`) exceeds what it pushes through on
   that ground (:func:`vegetation_limit`: the calibrated limit on flat ground, shrinking uphill
   with the wheels' traction).
2. Hazards are inflated by half the robot's width: the rest is where its centre can stand.
   ``calibrated`` grows each hazard sample to its whole 3 x 3 block of samples (at 0.5 m);
   ``calibrated-footprint`` only to the samples whose centre lies within half the robot's width
   of the hazard sample's square (:func:`inflation_element`), everything else the same.

   ``calibrated-fine`` reads rocks and vegetation as the physics meets them
   (:attr:`CalibratedTruth.rocks`, :attr:`CalibratedTruth.vegetation`): a rock blocks where a
   part of its solid (the hull the scene collides with, :func:`learch.world.rocks.rock_surface`)
   taller than the limit lies within half the robot's width of its centre, on pixels five times
   finer than the samples, and where a window holds a rock its crossing (step 3) is decided on
   those pixels (:func:`rock_blocked`); vegetation blocks where a metre of progress through it
   along the easier axis takes longer than the drive's ``stuck`` rule allows
   (:func:`crawl_time`, :func:`crawl_hazard`), not grown, since the resistance is already the
   field averaged over the robot's footprint. Slopes are as in ``calibrated``.
3. A cell is **impassable** unless, in its *window* (the cell and ``around_m`` = 1 m beyond each
   side: the local planner's 3 m corridor about a path through the cell's centre reaches that
   far past a 4 m cell), one 4-connected region of free samples touches all four sides of the
   window. The local planner can then get round whatever blocks the rest, whichever neighbour
   the path comes from and goes to; a partly blocked cell is impassable only as far as it
   cannot.
4. A passable cell costs, per metre, with ``f_s``, ``f_r``, ``f_v`` the measured time factors of
   along-track slope, roughness and vegetation::

       C = 1 + (mean f_s - 1) + (f_r(roughness) - 1) + (mean f_v - 1) + (1 - free share)

   ``mean f_s`` averages the slope factor over 16 headings (the along-track slope at heading
   ``φ`` from the fall line is ``atan(tan θ cos φ)``) and over the cell's free samples; ``mean
   f_v`` averages the vegetation factor over the free samples; the roughness is the cell's RMS
   height about its plane (:class:`learch.terrain.cells.CellStats`); the last term is the detour
   round the blocked share of the cell, a geometric estimate (not measured). The excess times
   add: each hazard is measured alone, and the sum is the first-order model of their joint
   delay. Time, not energy, because the verdicts and the comparisons of paths are in time; the
   calibration holds the energy curves too.

**handset** is the formula the project used before the calibration, kept for comparison and for
reproducing earlier results. Per cell, with ``θ`` the slope of the cell's best-fit ground plane
(rad), ``h_r`` the highest rock surface above the ground (m), ``a_r`` the fraction of the cell
covered by rock, ``ρ_v`` the vegetation density in [0, 1] and ``h_v`` its density-weighted height
(m)::

    C = 1 + w_s (θ / θ_max)^2                      slope: 0 on flat ground, w_s at the limit
          + w_r a_r min(h_r / h_ref, h_cap)        rubble: cover times (capped) relative height
          + w_v ρ_v min(h_v / v_ref, v_cap)        vegetation: density times (capped) height

    C = inf  where  θ > θ_max  or  h_r > h_max     too steep to climb, or a rock too tall to pass

Both are dimensionless costs per metre of travel, exactly 1 on flat open ground; the planner
multiplies them by the step length in metres.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from learch.errors import InputError
from learch.names import TRUTHS
from learch.terrain.calibration import DEFAULT_CALIBRATION, RobotCalibration, load_calibration
from learch.terrain.cells import CellStats, blocks, cell_grid, cell_stats, surface_layers
from learch.terrain.vegetation import VegetationDrag, traction_limit, vegetation_resistance
from learch.world.rocks import rock_surface
from learch.world.world import World

__all__ = [
    "AXES",
    "BLOCK_REASONS",
    "INFLATIONS",
    "ROCK_RULES",
    "ROCK_SUPERSAMPLE",
    "SIDES",
    "VEGETATION_RULES",
    "CalibratedTruth",
    "TrueCostConfig",
    "TruthMap",
    "blocked_axes",
    "calibrated_truth",
    "cost_from_stats",
    "crawl_hazard",
    "crawl_time",
    "crossing_sides",
    "default_calibration",
    "inflation_element",
    "rock_blocked",
    "true_cost",
    "truth_named",
    "vegetation_limit",
]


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


# --- the calibrated truth -------------------------------------------------------------------

BLOCK_REASONS = ("passable", "slope", "rock", "vegetation", "cut")
"""Why a cell is impassable (:attr:`TruthMap.reason` codes index this tuple): ``slope``, ``rock``
and ``vegetation`` when that hazard alone leaves no way across, ``cut`` when only the hazards
together do, ``passable`` otherwise."""

_HEADINGS = 16


@dataclass(frozen=True)
class CalibratedTruth:
    """The true cost from a robot's calibration (:mod:`learch.terrain.calibration`).

    See the module docstring for the formula. ``calibration`` None reads the bundled one
    (:data:`learch.terrain.calibration.DEFAULT_CALIBRATION`).
    """

    calibration: RobotCalibration | None = None
    """The robot's measured limits and curves; None for the bundled calibration."""
    half_width: float = 0.335
    """Half the robot's width, wheels included, m: blocked ground is inflated by it."""
    limit_margin: float = 1.0
    """Share of each measured limit the truth allows (1: the limit itself), in (0, 1]."""
    around_m: float = 1.0
    """How far beyond a cell the robot may go round what blocks it, m: the window whose
    crossing decides the cell reaches this far (the local planner's corridor reaches 3 m)."""
    inflation: str = "square"
    """How hazards grow by ``half_width`` (:data:`INFLATIONS`): ``square``, every sample up
    to ``ceil(half_width / resolution)`` samples away along both axes (at 0.5 m, the 3 x 3
    block: 0.5 m along the axes, 0.71 m diagonally); ``footprint``, the samples whose centre
    lies within ``half_width`` of a hazard sample's square (at 0.5 m, the four axis
    neighbours: a diagonal neighbour's centre is 0.354 m from the square's corner)."""

    rocks: str = "cap"
    """Where a rock blocks (:data:`ROCK_RULES`): ``mesh``, where any part of a rock's solid
    (the hull the physics drives against, :func:`learch.world.rocks.rock_surface`) taller than
    the calibrated limit lies within ``half_width`` of the robot's centre; ``cap``, where the
    perception layer's spherical cap over the rock's whole disc
    (:func:`learch.terrain.cells.surface_layers`) is taller than the limit at a sample, grown
    by ``inflation``."""
    vegetation: str = "limit"
    """Where vegetation blocks (:data:`VEGETATION_RULES`): ``crawl``, where the robot's
    centre, moving through it along the easier axis, would need more than ``crawl_time_s`` for
    ``crawl_window_m`` of progress (:func:`crawl_time`; the drive's ``stuck`` rule), not grown
    (the resistance is already the field averaged over the robot's footprint); ``limit``,
    every sample whose resistance exceeds the calibrated limit, grown by ``inflation``."""
    crawl_window_m: float = 1.0
    """The progress the ``crawl`` rule asks for, m (the drive's ``stuck_progress``)."""
    crawl_time_s: float = 10.0
    """The time the ``crawl`` rule allows for it, s (the drive's ``stuck_time``)."""

    def __post_init__(self) -> None:
        if self.calibration is not None and not isinstance(self.calibration, RobotCalibration):
            raise InputError(
                f"calibration must be a RobotCalibration or None, got {self.calibration!r}"
            )
        if not (math.isfinite(self.half_width) and self.half_width >= 0):
            raise InputError(f"half_width must be a finite number >= 0 m, got {self.half_width}")
        if not (math.isfinite(self.around_m) and 0.0 <= self.around_m <= 10.0):
            raise InputError(f"around_m must be a length in [0, 10] m, got {self.around_m!r}")
        if not 0.0 < self.limit_margin <= 1.0:
            raise InputError(f"limit_margin must lie in (0, 1], got {self.limit_margin!r}")
        _check_inflation(self.inflation)
        for name, rules in (("rocks", ROCK_RULES), ("vegetation", VEGETATION_RULES)):
            if getattr(self, name) not in rules:
                raise InputError(
                    f"{name} must be one of {', '.join(rules)}, got {getattr(self, name)!r}"
                )
        for name in ("crawl_window_m", "crawl_time_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a finite number > 0, got {value!r}")

    @property
    def robot(self) -> RobotCalibration:
        """The calibration in use."""
        return default_calibration() if self.calibration is None else self.calibration

    def limits(self) -> dict[str, float]:
        """The limits the truth applies: slope (deg, every heading), rock (m), vegetation (N)."""
        cal, m = self.robot, self.limit_margin
        return {
            "slope_deg": m * cal.slope_limit_deg,
            "rock_m": m * cal.limit("rock_m"),
            "vegetation_n": m * cal.limit("vegetation_n"),
        }


@functools.lru_cache(maxsize=4)
def _cached_calibration(path: str, mtime_ns: int) -> RobotCalibration:
    return load_calibration(path)


def default_calibration() -> RobotCalibration:
    """The bundled calibration (read once, and again only if the file changes)."""
    path = DEFAULT_CALIBRATION
    if not path.is_file():
        raise InputError(f"{path}: the bundled calibration is missing; run roughnav calibrate")
    return _cached_calibration(str(path), path.stat().st_mtime_ns)


@dataclass(frozen=True, eq=False)
class TruthMap:
    """The calibrated truth of one world, with the evidence behind it; ``(R, C)`` arrays."""

    cost: np.ndarray
    """Expected time per metre relative to flat open ground; ``inf`` where impassable."""
    reason: np.ndarray
    """int8 index into :data:`BLOCK_REASONS` (0 where passable)."""
    free: np.ndarray
    """Share of the cell's samples where the robot's centre can stand."""
    slope_time: np.ndarray
    """The slope term: heading-averaged time factor on the cell's free samples."""
    roughness_time: np.ndarray
    """The roughness term: time factor at the cell's roughness."""
    vegetation_time: np.ndarray
    """The vegetation term: mean time factor of the vegetation on the cell's free samples."""
    sides: np.ndarray
    """(R, C) int64, the sides of the cell's window (bit mask over :data:`SIDES`) touched by the
    free region that touches the most of them; a cell is passable where that is all four (15)."""
    sample_blocked: np.ndarray
    """(H, W) bool, samples where the robot's centre cannot stand (hazards inflated)."""
    sample_slope_deg: np.ndarray
    """(H, W) float64, the ground's slope at each sample (central differences), degrees."""


SIDES = ("south", "north", "west", "east")
"""The sides of a cell, in the bit order of :attr:`TruthMap.sides` (bit 0: south)."""


def _windows(a: np.ndarray, k: int, margin: int) -> np.ndarray:
    """Each cell's window of ``a`` (its ``k x k`` samples and ``margin`` more on every side,
    the edge sample repeated beyond the map), a ``(R, C, n, n)`` view."""
    rows, cols = a.shape[0] // k, a.shape[1] // k
    n = k + 2 * margin
    padded = np.pad(np.asarray(a, dtype=bool), margin, mode="edge")
    return np.lib.stride_tricks.sliding_window_view(padded, (n, n))[::k, ::k][:rows, :cols]


def _window_regions(
    free: np.ndarray, k: int, margin: int, where: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, int]:
    """The 4-connected regions of ``free`` in each cell's window (see :func:`crossing_sides`).

    Returns ``(sides, window_of, cells)``: per region (label 1 on; entry 0 is no region) the bit
    mask over :data:`SIDES` of the window sides it touches, and the flat index of its window
    among the cells (of ``where``, a ``(R, C)`` bool mask, when given).
    """
    rows, cols = free.shape[0] // k, free.shape[1] // k
    n = k + 2 * margin
    windows = _windows(free, k, margin)
    if where is None:
        stack = np.ascontiguousarray(windows).reshape(rows * cols, n, n)
    else:
        stack = np.ascontiguousarray(windows[where])
    structure = np.zeros((3, 3, 3), dtype=bool)
    structure[1] = ndimage.generate_binary_structure(2, 1)  # no links between windows
    labels, count = ndimage.label(stack, structure=structure)
    mask = np.zeros(count + 1, dtype=np.int64)
    for bit, side in enumerate(
        (labels[:, 0, :], labels[:, -1, :], labels[:, :, 0], labels[:, :, -1])
    ):
        mask |= (np.bincount(side.ravel(), minlength=count + 1) > 0).astype(np.int64) << bit
    mask[0] = 0
    window_of = np.zeros(count + 1, dtype=np.int64)
    window_of[labels.ravel()] = np.repeat(np.arange(len(stack)), n * n)
    return mask, window_of, len(stack)


def crossing_sides(
    free: np.ndarray, k: int, margin: int = 0, where: np.ndarray | None = None
) -> np.ndarray:
    """Per cell, the sides of its window touched by the one 4-connected region of ``free``
    samples in the window that touches the most of them: a bit mask over :data:`SIDES`,
    ``(R, C)`` int64 (15: all four).

    A cell's window is its ``k x k`` samples and ``margin`` samples more on every side (beyond
    the map's edge, the edge sample repeated); regions do not link across windows. With
    ``where`` (``(R, C)`` bool) only those cells are looked at; the others get 0.
    """
    rows, cols = free.shape[0] // k, free.shape[1] // k
    mask, window_of, cells = _window_regions(free, k, margin, where)
    touched = np.array([bin(m).count("1") for m in range(16)])[mask]
    best = np.zeros(cells, dtype=np.int64)  # the most sides first, then the larger mask
    np.maximum.at(best, window_of[1:], 16 * touched[1:] + mask[1:])
    if where is None:
        return (best % 16).reshape(rows, cols)
    out = np.zeros((rows, cols), dtype=np.int64)
    out[where] = best % 16
    return out


AXES = ("south-north", "west-east")
"""The two crossings of a cell's window, in the bit order of :func:`blocked_axes`."""


def blocked_axes(free: np.ndarray, k: int, margin: int = 0) -> np.ndarray:
    """Per cell, the crossings of its window that no one 4-connected region of ``free``
    samples makes: a bit mask over :data:`AXES`, ``(R, C)`` int64 (0: both are open).

    Bit 0 is set where no region joins the window's south and north sides, bit 1 where none
    joins its west and east sides; the window is that of :func:`crossing_sides`. A region that
    joins south to north and one that joins west to east must meet, so both crossings are open
    exactly where one region touches all four sides (``crossing_sides == 15``): an impassable
    cell is one that at least one of the two crossings cannot get across.

    >>> free = np.ones((4, 4), dtype=bool)
    >>> free[2, :] = False  # a wall from west to east: no way from south to north
    >>> blocked_axes(free, 4).tolist()
    [[1]]
    """
    mask, window_of, cells = _window_regions(free, k, margin)
    open_ = np.zeros(cells, dtype=np.int64)
    np.bitwise_or.at(open_, window_of[1:], ((mask[1:] & 3) == 3) | (((mask[1:] & 12) == 12) << 1))
    return (3 & ~open_).reshape(free.shape[0] // k, free.shape[1] // k)


def vegetation_limit(calibration: RobotCalibration, slope_deg: np.ndarray) -> np.ndarray:
    """The vegetation resistance (N) the robot pushes through uphill on ``slope_deg`` (deg).

    On flat ground it is the calibrated ``vegetation_n``; at the climb limit ``θ_c`` nothing is
    left. In between, the wheels' Coulomb traction on a slope ``σ``, ``m g (μ cos σ - sin σ)``
    with ``μ = tan θ_c`` (the climb limit read as the friction angle), scales it by
    ``sin(θ_c - σ) / sin θ_c`` (:func:`learch.terrain.vegetation.traction_limit`).

    >>> cal_like = type("C", (), {"limit": lambda self, n: {"climb_deg": 30.0,
    ...                                                      "vegetation_n": 600.0}[n]})()
    >>> vegetation_limit(cal_like, np.array([0.0, 30.0, 40.0])).round(6).tolist()
    [600.0, 0.0, 0.0]
    """
    climb = math.radians(calibration.limit("climb_deg"))
    sigma = np.radians(np.clip(slope_deg, 0.0, math.degrees(climb)))
    return traction_limit(calibration.limit("vegetation_n"), sigma, climb)


def crawl_time(
    calibration: RobotCalibration,
    resistance: np.ndarray,
    slope_deg: np.ndarray,
    margin: float = 1.0,
    drag: VegetationDrag | None = None,
) -> np.ndarray:
    """Seconds per metre the robot's centre needs through ``resistance`` (N) uphill on
    ``slope_deg`` (deg), same shape.

    Up to what it pushes through there (:func:`vegetation_limit`, times ``margin``) this is the
    calibration's measured time factor over the flat speed, read at the resistance scaled to
    level ground. Beyond it the robot crawls: its wheels push with the force that meets the
    drag at the limit's speed (:meth:`VegetationDrag.force`), and the speed is where the drag
    law meets that push (:meth:`VegetationDrag.speed_at`), falling as ``1 / R`` once it is
    below the law's ``speed_scale``. The two agree at the limit.
    """
    drag = VegetationDrag() if drag is None else drag
    curve = calibration.curves["vegetation"]
    level = margin * calibration.limit("vegetation_n")
    limit = np.maximum(margin * vegetation_limit(calibration, slope_deg), 1e-9)
    resistance = np.asarray(resistance, dtype=np.float64)
    speed_at_limit = calibration.flat_speed / float(curve.time_at(np.asarray(level)))
    measured = curve.time_at(np.minimum(resistance * (level / limit), level))
    push = drag.force(1.0, speed_at_limit) * limit
    with np.errstate(divide="ignore"):
        beyond = 1.0 / drag.speed_at(resistance, push)
    return np.where(resistance <= limit, measured / calibration.flat_speed, beyond)


def crawl_hazard(
    seconds_per_m: np.ndarray, resolution: float, window: float, allowed: float
) -> np.ndarray:
    """Samples where ``window`` m of progress through them, along the easier of the two axes,
    takes longer than ``allowed`` s: ``seconds_per_m`` averaged over the window centred on the
    sample (trapezoid weights over ``round(window / resolution)`` steps), the lesser of the row
    and column averages, above ``allowed / window``.

    >>> tau = np.ones((1, 7)); tau[0, 3] = 30.0  # one slow sample, 0.5 m apart
    >>> crawl_hazard(tau, 0.5, 1.0, 10.0).astype(int).tolist()  # (1 + 2 * 30 + 1) / 4 = 15.5
    [[0, 0, 0, 1, 0, 0, 0]]
    >>> crawl_hazard(np.ones((3, 3)) * 9.0, 0.5, 1.0, 10.0).any()
    np.False_
    """
    steps = max(round(window / resolution), 1)
    weights = np.ones(steps + 1)
    weights[[0, -1]] = 0.5
    weights /= weights.sum()
    if steps % 2:  # an odd count of steps: centre the window between the middle samples
        weights = np.r_[weights, 0.0]
    along = [ndimage.correlate1d(seconds_per_m, weights, axis=a, mode="nearest") for a in (0, 1)]
    return np.minimum(*along) > allowed / window


ROCK_SUPERSAMPLE = 5
"""Pixels per sample along each axis on which the ``mesh`` rock rule reads the rocks (odd:
the centre pixel of each sample's block is the sample)."""


def rock_blocked(world: World, limit_m: float, half_width: float) -> np.ndarray:
    """Where the robot's centre has a part of a rock taller than ``limit_m`` within
    ``half_width`` (m): the ``mesh`` rule of :attr:`CalibratedTruth.rocks`, on pixels
    :data:`ROCK_SUPERSAMPLE` times finer than the samples, ``(H s, W s)`` bool.

    The rocks' solids are read on those pixels (:func:`learch.world.rocks.rock_surface`) and
    grown by a disc of ``half_width``, so a rock narrower than a sample blocks only as far as it
    reaches, and a gap between two rocks stays open where the robot fits through it.
    """
    s = ROCK_SUPERSAMPLE
    tall = rock_surface(world, s, min_height=limit_m) > limit_m
    reach = half_width / (world.resolution / s) + 1e-9  # in pixels; "within" includes it
    n = math.floor(reach)
    if n >= 1 and tall.any():
        ys, xs = np.mgrid[-n : n + 1, -n : n + 1]
        tall = ndimage.binary_dilation(tall, structure=np.hypot(ys, xs) <= reach)
    return tall


ROCK_RULES = ("cap", "mesh")
"""How :class:`CalibratedTruth` finds the samples a rock blocks."""
VEGETATION_RULES = ("limit", "crawl")
"""How :class:`CalibratedTruth` finds the samples vegetation blocks."""


INFLATIONS = ("square", "footprint")
"""How :class:`CalibratedTruth` grows hazards by half the robot's width."""


def _check_inflation(rule: str) -> None:
    if rule not in INFLATIONS:
        raise InputError(f"inflation must be one of {', '.join(INFLATIONS)}, got {rule!r}")


def inflation_element(half_width: float, resolution: float, rule: str) -> np.ndarray | None:
    """The structuring element that grows a hazard mask by ``half_width`` (m) on samples of
    ``resolution`` (m) by ``rule`` (:data:`INFLATIONS`); None where nothing grows.

    >>> inflation_element(0.335, 0.5, "square").astype(int).tolist()
    [[1, 1, 1], [1, 1, 1], [1, 1, 1]]
    >>> inflation_element(0.335, 0.5, "footprint").astype(int).tolist()
    [[0, 1, 0], [1, 1, 1], [0, 1, 0]]
    """
    _check_inflation(rule)
    reach = math.ceil(half_width / resolution - 1e-9)
    if reach <= 0:
        return None
    if rule == "square":
        return np.ones((2 * reach + 1,) * 2, dtype=bool)
    # distance from a sample's centre to the square of the hazard sample at the origin
    gap = np.maximum(np.abs(np.arange(-reach, reach + 1)) * resolution - resolution / 2, 0.0)
    return np.hypot(gap[:, None], gap[None, :]) < half_width


def calibrated_truth(
    world: World, cell_size: float = 4.0, truth: CalibratedTruth | None = None
) -> TruthMap:
    """The calibrated true cost of ``world`` and why each cell costs what it does.

    See the module docstring for the formula and :class:`TruthMap` for what is returned.
    """
    truth = CalibratedTruth() if truth is None else truth
    cal, lim = truth.robot, truth.limits()
    k, rows, cols = cell_grid(world, cell_size)
    res = world.resolution
    gy, gx = np.gradient(world.elevation, res)
    grad = np.hypot(gx, gy)
    slope_deg = np.degrees(np.arctan(grad))
    resistance = vegetation_resistance(world)
    grow = inflation_element(truth.half_width, res, truth.inflation)

    def inflate(mask: np.ndarray) -> np.ndarray:
        return ndimage.binary_dilation(mask, structure=grow) if grow is not None else mask

    s = ROCK_SUPERSAMPLE
    rock_px = None
    if truth.rocks == "mesh":
        rock_px = rock_blocked(world, lim["rock_m"], truth.half_width)
        rock = rock_px[s // 2 :: s, s // 2 :: s]  # at the samples themselves
    else:
        rock = inflate(surface_layers(world).rock_height > lim["rock_m"])
    if truth.vegetation == "crawl":
        seconds = crawl_time(cal, resistance, slope_deg, truth.limit_margin)
        vegetation = crawl_hazard(seconds, res, truth.crawl_window_m, truth.crawl_time_s)
    else:
        vegetation = inflate(resistance > truth.limit_margin * vegetation_limit(cal, slope_deg))
    # Each hazard's samples where the robot's centre cannot stand.
    hazards = {
        "slope": inflate(slope_deg > lim["slope_deg"]),
        "rock": rock,
        "vegetation": vegetation,
    }
    margin = round(truth.around_m / res)
    blocked = hazards["slope"] | hazards["rock"] | hazards["vegetation"]
    free = ~blocked
    sides = crossing_sides(free, k, margin)
    alone = {name: crossing_sides(~hazards[name], k, margin) for name in ("slope", "vegetation")}
    if rock_px is None:
        alone["rock"] = crossing_sides(~rock, k, margin)
    else:
        # Where a window holds a rock, its crossing is decided on the rocks' pixels: the free
        # space between rocks is finer than the samples.
        touched = rock_px.reshape(rock.shape[0], s, rock.shape[1], s).any(axis=(1, 3))
        near = _windows(touched, k, margin).any(axis=(-1, -2))
        alone["rock"] = np.full((rows, cols), 15, dtype=np.int64)
        if near.any():
            other = np.repeat(np.repeat(hazards["slope"] | vegetation, s, axis=0), s, axis=1)
            fine = crossing_sides(~(rock_px | other), k * s, margin * s, where=near)
            sides = np.where(near, fine, sides)
            alone["rock"][near] = crossing_sides(~rock_px, k * s, margin * s, where=near)[near]
    passable = sides == 15
    reason = np.zeros((rows, cols), dtype=np.int8)
    for code, name in enumerate(BLOCK_REASONS[1:4], start=1):
        reason[(alone[name] != 15) & ~passable & (reason == 0)] = code
    reason[~passable & (reason == 0)] = BLOCK_REASONS.index("cut")

    # Time factors of the free ground, each relative to flat open ground.
    fb = blocks(free, k).astype(np.float64)
    n_free = np.maximum(fb.sum(axis=-1), 1.0)
    phi = (np.arange(_HEADINGS) + 0.5) * (2 * np.pi / _HEADINGS)
    along = np.degrees(np.arctan(grad[..., None] * np.cos(phi)))  # (H, W, headings)
    slope_factor = cal.curves["slope"].time_at(along).mean(axis=-1)
    slope_time = (blocks(slope_factor, k) * fb).sum(axis=-1) / n_free
    veg_factor = cal.curves["vegetation"].time_at(resistance)
    vegetation_time = (blocks(veg_factor, k) * fb).sum(axis=-1) / n_free
    stats = cell_stats(world, cell_size)
    roughness_time = cal.curves["roughness"].time_at(stats.roughness)
    detour = 1.0 - fb.mean(axis=-1)
    cost = 1.0 + (slope_time - 1.0) + (roughness_time - 1.0) + (vegetation_time - 1.0) + detour
    cost = np.maximum(cost, MIN_COST)
    cost[~passable] = np.inf
    return TruthMap(
        cost=cost,
        reason=reason,
        free=fb.mean(axis=-1),
        slope_time=slope_time,
        roughness_time=roughness_time,
        vegetation_time=vegetation_time,
        sides=sides,
        sample_blocked=blocked,
        sample_slope_deg=slope_deg,
    )


MIN_COST = 0.1
"""Floor of the calibrated cost per metre (a steep descent can be faster than flat ground)."""

Truth = TrueCostConfig | CalibratedTruth


def truth_named(truth: str | Truth | None, calibration: str | None = None) -> Truth:
    """The truth of a name of :data:`learch.names.TRUTHS` (None: ``calibrated``), or ``truth``.

    ``calibration`` names the robot's calibration file behind the calibrated truth (None: the
    bundled one); it is read and checked here (:func:`learch.terrain.calibration.load_calibration`).
    """
    if isinstance(truth, TrueCostConfig | CalibratedTruth):
        return truth
    if truth not in (None, *TRUTHS):
        raise InputError(f"truth must be one of {', '.join(TRUTHS)}, got {truth!r}")
    if truth == "handset":
        if calibration is not None:
            raise InputError("a calibration file applies to the calibrated truth, not to handset")
        return TrueCostConfig()
    rules = CALIBRATED_TRUTHS[truth or "calibrated"]
    if calibration is None:
        default_calibration()  # a missing or stale bundled file fails here, not mid-run
        return CalibratedTruth(**rules)
    return CalibratedTruth(calibration=load_calibration(calibration), **rules)


CALIBRATED_TRUTHS = {
    "calibrated": {},
    "calibrated-footprint": {"inflation": "footprint"},
    "calibrated-fine": {"rocks": "mesh", "vegetation": "crawl"},
}
"""The rules of each calibrated truth of :data:`learch.names.TRUTHS`, as
:class:`CalibratedTruth` settings."""


def true_cost(world: World, cell_size: float = 4.0, truth: str | Truth | None = None) -> np.ndarray:
    """The hidden true cost of ``world`` on cells of ``cell_size`` metres.

    Parameters
    ----------
    world : World
    cell_size : float
        Cell edge, metres; a whole multiple of the world resolution that divides the map.
    truth : str (:data:`learch.names.TRUTHS`), TrueCostConfig or CalibratedTruth, optional
        Which truth: the calibrated one (None, the default), the calibrated one with hazards
        grown by the robot's footprint, the one with rocks' solids and crawling through
        vegetation, or the hand-set formula, by name or with its settings.

    Returns
    -------
    (R, C) float64
        Cost per metre of travel, 1 on flat open ground, ``inf`` where impassable.

    Examples
    --------
    >>> w = World(elevation=np.zeros((16, 16)), resolution=0.5)
    >>> true_cost(w, 4.0, "handset").tolist()
    [[1.0, 1.0], [1.0, 1.0]]
    >>> true_cost(w, 4.0).tolist()
    [[1.0, 1.0], [1.0, 1.0]]
    """
    model = truth_named(truth)
    if isinstance(model, TrueCostConfig):
        return cost_from_stats(cell_stats(world, cell_size), model)
    return calibrated_truth(world, cell_size, model).cost
