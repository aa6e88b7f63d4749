"""Local path refinement: dodge the small obstacles a coarse global path cannot see.

The global planner works on 4 m cells, where a single rock 0.3 m tall is invisible; a real
robot stack runs a local planner under it that keeps to the global path's corridor and steers
around what its sensors (here: the map) show at a finer scale. :func:`refine_path` is that
layer for the simulator. It is applied, identically, to every path before
:func:`sim.rollout.drive` smooths and follows it, so that a comparison of global planners stays
fair: refinement repairs what a local planner would, and nothing more.

On the world's elevation grid (``world.resolution``, 0.5 m by default) :func:`obstacle_cost`
builds a fine cost per metre of ``1 + hazards``:

- **rocks** taller than ``step_height`` (the robot's ground clearance) cost ``obstacle_cost``
  over their footprint inflated by the robot's ``half_width``, then a linear ramp from
  ``buffer_cost`` down to 0 over the next ``buffer`` metres (so that the path keeps clear of
  them after smoothing); lower rocks are driven over and cost nothing;
- **slopes**: an elevation sample whose gradient is steeper than ``max_slope`` costs
  ``obstacle_cost``;
- **vegetation** adds its resistance
  (:func:`learch.terrain.vegetation.vegetation_resistance`, N) divided by
  ``vegetation_scale``, and costs ``obstacle_cost`` from ``vegetation_limit`` on, where it
  stalls the robot.

:func:`refine_path` leaves a path that touches no hazard above ``trigger`` as it is. Otherwise
it makes every sample farther than ``corridor`` from the path (or closer than ``edge_margin`` to
the edge of the terrain) impassable, adds ``deviation_cost * (d / corridor)^2`` at distance
``d`` from the path (which keeps the refined path on the global one where nothing is in the
way), plans start to goal with :func:`learch.planning.planner.plan` and returns the cells' centres
with the exact start and goal. All costs are finite inside the corridor, so a refined path always
exists there and crosses an obstacle only where the corridor holds no way around it: a path
across a wall of rocks or down a ravine still fails, as it should.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from scipy import ndimage

from learch.errors import InputError, NoPathError
from learch.grid import disc_window, xy_to_cells
from learch.planning.paths import cells_to_polyline, polyline_to_cells
from learch.planning.planner import plan
from learch.terrain.vegetation import traction_limit, vegetation_resistance
from learch.world.world import World
from sim.configs import LocalConfig
from sim.control import check_path
from sim.scene import terrain_extent

logger = logging.getLogger(__name__)


def _rock_clearance(world: World, config: LocalConfig, reach: float) -> np.ndarray:
    """Distance (m) from each sample to the edge of the nearest tall rock, capped at ``reach``."""
    clearance = np.full(world.shape, reach)
    tall = world.rock_height > config.step_height
    for (px, py), radius in zip(world.rock_xy[tall], world.rock_radius[tall], strict=True):
        found = disc_window((px, py), radius + reach, world.resolution, world.origin, world.shape)
        if found is None:
            continue
        rows, cols, ys, xs = found
        d = np.hypot(xs[None, :] - px, ys[:, None] - py) - radius
        window = clearance[rows, cols]
        np.minimum(window, d, out=window)
    return clearance


def obstacle_cost(world: World, config: LocalConfig | None = None) -> np.ndarray:
    """The fine cost of the local planner on the world's elevation grid (see the module doc).

    Parameters
    ----------
    world : learch.world.world.World
    config : LocalConfig, optional

    Returns
    -------
    (H, W) float64
        Cost per metre, ``>= 1`` and finite everywhere: ``1`` on free, gentle ground.

    Examples
    --------
    >>> w = World(np.zeros((8, 8)), rock_xy=[[2.0, 2.0]], rock_radius=[0.3],
    ...           rock_height=[0.4], rock_seed=[0])
    >>> c = obstacle_cost(w)
    >>> float(c[3, 3]), float(c[0, 7]), bool(1.0 < c[3, 5] < 1000.0)
    (1000.0, 1.0, True)
    """
    config = LocalConfig() if config is None else config
    if not isinstance(config, LocalConfig):
        raise InputError(f"config must be a LocalConfig, got {type(config).__name__}")
    if not isinstance(world, World):
        raise InputError(f"world must be a learch.world.world.World, got {type(world).__name__}")
    reach = config.half_width + config.buffer
    clearance = _rock_clearance(world, config, reach)
    resistance = vegetation_resistance(world, config.vegetation)
    cost = 1.0 + resistance / config.vegetation_scale
    if config.buffer > 0:
        ramp = np.clip((reach - clearance) / config.buffer, 0.0, 1.0)
        cost += config.buffer_cost * ramp
    gy, gx = np.gradient(world.elevation, world.resolution)
    grade = np.hypot(gx, gy)
    steep = grade > math.tan(config.max_slope)
    stall = config.vegetation_limit
    if config.traction_angle is not None:
        sigma = np.minimum(np.arctan(grade), config.traction_angle)
        stall = traction_limit(stall, sigma, config.traction_angle)
    lethal = steep | (clearance <= config.half_width) | (resistance >= stall)
    cost[lethal] = np.maximum(cost[lethal], config.obstacle_cost)
    return cost


def _corridor(world: World, cells: np.ndarray, config: LocalConfig) -> np.ndarray:
    """Distance (m) of every sample to the rasterised path, inf beyond the corridor or edge."""
    on_path = np.ones(world.shape, dtype=bool)
    on_path[cells[:, 0], cells[:, 1]] = False
    dist = ndimage.distance_transform_edt(on_path) * world.resolution
    xmin, ymin, xmax, ymax = terrain_extent(world)
    h, m = world.resolution, config.edge_margin
    xs = world.origin[0] + (np.arange(world.shape[1]) + 0.5) * h
    ys = world.origin[1] + (np.arange(world.shape[0]) + 0.5) * h
    bad_x = (xs < xmin + m) | (xs > xmax - m)
    bad_y = (ys < ymin + m) | (ys > ymax - m)
    near_edge = bad_y[:, None] | bad_x[None, :]
    dist[(dist > config.corridor) | near_edge] = np.inf
    return dist


def refine_path(
    world: World,
    path_xy: np.ndarray,
    config: LocalConfig | None = None,
    cost: np.ndarray | None = None,
) -> np.ndarray:
    """Refine a global path around the small obstacles in its corridor (see the module doc).

    Parameters
    ----------
    world : learch.world.world.World
    path_xy : (K, 2) float64, metres
        The global path, K >= 2, every vertex on the world's grid.
    config : LocalConfig, optional
    cost : (H, W) float64, optional
        :func:`obstacle_cost` of ``world`` and ``config``, to reuse it across paths.

    Returns
    -------
    (M, 2) float64, metres
        The refined path: the same start and goal (exactly) and, in between, the centres of the
        fine cells it crosses, projected onto the global path where they are the global path's
        own cells. The input itself (as float64) when it touches no hazard above
        ``config.trigger``, or when no path joins its ends inside the corridor (which only the
        terrain's edge can cause).

    Raises
    ------
    InputError
        If the path is malformed or leaves the grid, or ``cost`` has the wrong shape.

    Examples
    --------
    >>> w = World(np.zeros((40, 40)), rock_xy=[[10.0, 10.0]], rock_radius=[0.5],
    ...           rock_height=[0.4], rock_seed=[0])
    >>> path = np.array([[3.0, 10.0], [17.0, 10.0]])
    >>> refined = refine_path(w, path)
    >>> refined[0].tolist(), refined[-1].tolist()
    ([3.0, 10.0], [17.0, 10.0])
    >>> float(np.abs(refined[:, 1] - 10.0).max()) > 1.0  # it went round the rock
    True
    >>> refine_path(World(np.zeros((40, 40))), path).tolist()  # nothing in the way
    [[3.0, 10.0], [17.0, 10.0]]
    """
    config = LocalConfig() if config is None else config
    if not isinstance(config, LocalConfig):
        raise InputError(f"config must be a LocalConfig, got {type(config).__name__}")
    if not isinstance(world, World):
        raise InputError(f"world must be a learch.world.world.World, got {type(world).__name__}")
    xy = check_path(path_xy)
    h, origin = world.resolution, world.origin
    cells = polyline_to_cells(xy, h, origin, world.shape)
    if cost is None:
        cost = obstacle_cost(world, config)
    elif np.shape(cost) != world.shape:
        raise InputError(f"cost has shape {np.shape(cost)}, the world's grid is {world.shape}")
    if float(cost[cells[:, 0], cells[:, 1]].max()) - 1.0 <= config.trigger:
        return xy
    dist = _corridor(world, cells, config)
    rows, cols = np.nonzero(np.isfinite(dist))
    ends = xy_to_cells(xy[[0, -1]], h, origin)
    rows, cols = np.concatenate([rows, ends[:, 0]]), np.concatenate([cols, ends[:, 1]])
    r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    d = dist[r0:r1, c0:c1]
    local = cost[r0:r1, c0:c1] + config.deviation_cost * (d / config.corridor) ** 2
    ends = ends - np.array([r0, c0])
    # The ends are exact points of the global path: always enterable, even near the edge.
    local[ends[:, 0], ends[:, 1]] = cost[ends[:, 0] + r0, ends[:, 1] + c0]
    try:
        route, _ = plan(local, ends[0], ends[1], cell_size=h)
    except NoPathError:
        logger.info("no local path joins the ends inside the corridor; keeping the global path")
        return xy
    route = route + np.array([r0, c0])
    if len(route) == 1:
        return xy[[0, -1]].copy()
    out = cells_to_polyline(route, h, origin)
    # Where the refined path runs on the global path's own cells, it follows the global path
    # itself rather than the cells' centres, which lie up to half a cell off it.
    on_path = dist[route[:, 0], route[:, 1]] == 0.0
    out[on_path] = _project(out[on_path], xy)
    out[0], out[-1] = xy[0], xy[-1]
    keep = np.concatenate([[True], np.hypot(*np.diff(out, axis=0).T) > 1e-9])
    return out[keep]


def _project(points: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """The nearest point of the polyline ``xy`` (K, 2) to each of ``points`` (N, 2), metres."""
    a, b = xy[:-1], xy[1:]
    ab = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    t = np.einsum("nij,ij->ni", points[:, None, :] - a[None], ab) / length2
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    nearest = np.argmin(np.sum((foot - points[:, None, :]) ** 2, axis=-1), axis=1)
    return foot[np.arange(len(points)), nearest]
