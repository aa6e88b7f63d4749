"""Receding-horizon navigation: plan on what the robot has sensed, drive, sense again, replan.

:func:`navigate` drives from a start to a goal on a world the robot does not know. It starts
with no map; while it drives (one :func:`sim.rollout.drive`, through its replanning hook):

1. **Sense.** Every ``scan_period`` seconds the mast LiDAR (:class:`sim.lidar.MastScanner`,
   range ``sensor_range``) scans from where the robot stands.
2. **Fuse.** The returns join a growing store (:class:`SensedMap`). At each replanning, the
   map is coded again in square tiles of ``tile`` cells: a tile is due when one of its cells
   has ``refresh`` times the returns of its last coding (and at least ``min_ground_points``).
   Due tiles that touch (8-connected) are coded together, in one window: the box around them
   and a ring of ``margin`` cells, from *all* the returns over it
   (:func:`learch.terrain.sensed.annotate_cloud`, the sensed entities of ``roughnav world
   annotate --cloud``), and the learned cost is computed for that window alone. A cell is
   **known** once it has held ``min_ground_points`` ground returns (it stays known); only
   the group's cells are written back, the rest of the window is context. With
   ``free_space="carve"`` the store also keeps the lowest height each pixel was crossed at by
   a ray (:func:`learch.terrain.sensed.carve`), and the robot slope coding lowers the unseen
   ground to it, so a rim whose drop the mast cannot see reads as a drop.
3. **Price.** Known cells cost what the model says of their sensed features; unknown cells
   cost the **prior**: ``unknown_cost`` times the model's cost of a flat, empty cell (level
   ground, no rubble, no vegetation), so ``unknown_cost = 1`` is optimistic ("free space").
   With ``perception="truth"`` known cells take the truth's coding instead (a diagnosis of
   what sensing errors cost).
4. **Replan.** Every ``replan_period`` seconds, A* (:func:`learch.planning.planner.plan`)
   to the goal cell from the cell ``commit_distance`` ahead along the current path, which the
   new path keeps to. The search is reused where it pays: when no cost changed and that cell
   is still on the route, the route stays as it is (by Bellman's principle it is still
   optimal). A new route replaces the current one only if it costs less than ``1 -
   switch_margin`` times the rest of the current one (hysteresis). Then the local planner
   gets the new path from the robot's position (:func:`sim.rollout.prepare_path`) and the
   follower switches to it.

The physics, the local planner, the verdicts and the trace are :func:`sim.rollout.drive`'s.
The same inputs give the same navigation: the scans' draws follow ``seed`` and the order of
the scans, which the simulated clock fixes.

Compared with following the plan made once on the whole map (:func:`full_map_plan`), it
reports the replans, the share of the map seen and the distance driven.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy import ndimage

from learch.errors import InputError, NoPathError
from learch.grid import xy_to_cells
from learch.planning.paths import cells_to_xy
from learch.planning.planner import cells_to_polyline, path_cost, plan
from learch.terrain.annotate import ARRAY_FIELDS, Annotations
from learch.terrain.cells import cell_grid
from learch.terrain.pointcloud import PointCloud
from learch.terrain.sensed import SensedConfig, annotate_cloud, carve
from learch.world.world import World
from sim.configs import DriveConfig, NavConfig

__all__ = [
    "NavConfig",
    "NavResult",
    "SensedMap",
    "full_map_plan",
    "navigate",
    "prior_cost",
]


def prior_cost(model: Any) -> float:
    """The model's cost (per metre) of a flat, empty cell: level ground, nothing on it."""
    zero, zero3 = np.zeros((1, 1)), np.zeros((1, 1, 3))
    flat = Annotations(
        vegetation=zero,
        rubble=zero,
        slope=zero,
        plane_normal=np.array([[[0.0, 0.0, 1.0]]]),
        plane_d=zero,
        veg_center=zero3,
        veg_radius=zero,
        rubble_center=zero3,
        rubble_radius=zero,
        cell_size=model.cell_size,
        slope_scale=model.slope_scale,
    )
    return float(model.annotations_cost(flat)[0, 0])


class SensedMap:
    """The per-cell map of sensed entities that grows as scans come in (module docstring, 2).

    Parameters
    ----------
    world : World
        Gives the map's extent, CRS and id only (as :func:`annotate_cloud`).
    cell_size : float
        Cell edge, metres; divides the map.
    slope_scale : str
        The slope coding of the annotations (the model's).
    config : SensedConfig, optional
    margin : int
        Cells of context around each window of re-annotated tiles.
    tile : int
        Edge of the square tiles (cells) by which cells are re-annotated; due tiles that
        touch are coded together in one window.
    refresh : float
        A cell is coded again once its returns have grown this many times over since its
        last coding (and first once it holds ``config.min_ground_points``), so each cell is
        coded a few times at most.
    carve : bool
        Keep the free space of the rays (:func:`learch.terrain.sensed.carve`, from the
        stations :meth:`add` is given) and code the robot slope with it.
    """

    def __init__(
        self,
        world: World,
        cell_size: float,
        slope_scale: str,
        config: SensedConfig | None = None,
        margin: int = 1,
        tile: int = 4,
        refresh: float = 2.0,
        carve: bool = True,
    ) -> None:
        self.world, self.h, self.slope_scale = world, float(cell_size), slope_scale
        self.config = SensedConfig() if config is None else config
        self.margin = margin
        self.k, rows, cols = cell_grid(world, cell_size)
        self.shape = (rows, cols)
        self.known = np.zeros(self.shape, bool)
        """(R, C) bool: cells that have held enough ground returns (never unset)."""
        self.points = np.zeros(self.shape, np.int64)
        """(R, C) int64: returns per cell so far."""
        self.fields: dict[str, np.ndarray] = {
            name: np.zeros((*self.shape, 3) if name.endswith(("center", "normal")) else self.shape)
            for name in ARRAY_FIELDS
        }
        self.fields["plane_normal"][..., 2] = 1.0
        self._xyz: list[np.ndarray] = []
        self._hit: list[np.ndarray] = []
        self._cell: list[np.ndarray] = []
        self._dirty = np.zeros(self.shape, bool)
        self._annotated = np.zeros(self.shape, np.int64)  # returns at the last annotation
        self.tile, self.refresh = tile, refresh
        self.kp = round(self.h / self.config.pixel)  # pixels of the ground raster per cell
        self.ceiling = np.full((rows * self.kp, cols * self.kp), np.inf) if carve else None
        """(H, W) float64 at ``config.pixel``, or None: the height the ground lies below, from
        the rays that crossed each pixel (``inf`` where none did)."""

    def add(self, xyz: np.ndarray, hit: np.ndarray, station: np.ndarray | None = None) -> None:
        """Store the returns ``xyz`` (n, 3) and their hit classes ``hit`` (n,) over the map;
        with the scan's ``station`` (3,), also the free space its rays crossed."""
        if self.ceiling is not None and station is not None and len(xyz):
            carve(self.ceiling, self.world.origin, self.config.pixel, station, xyz)
        cells = xy_to_cells(xyz[:, :2], self.h, self.world.origin)
        over = (cells >= 0).all(axis=1) & (cells < np.array(self.shape)).all(axis=1)
        if not over.any():
            return
        cells = cells[over]
        flat = cells[:, 0] * self.shape[1] + cells[:, 1]
        self._xyz.append(xyz[over])
        self._hit.append(hit[over])
        self._cell.append(flat)
        np.add.at(self.points.ravel(), flat, 1)
        self._dirty.ravel()[flat] = True

    def fuse(self) -> list[tuple[tuple[slice, slice], Annotations, np.ndarray]]:
        """Re-annotate the tiles that need it (module docstring, 2).

        Returns
        -------
        list of ((rows, cols), Annotations, (r, c) bool)
            Per window annotated (a group of touching due tiles): its slices of the map (the
            group's box and its ring), its annotations and the mask of its cells written back.
        """
        enough = np.maximum(self.refresh * self._annotated, self.config.min_ground_points)
        due = self._dirty & (self.points >= enough)
        if not due.any():
            return []
        if len(self._cell) > 1:
            self._xyz = [np.concatenate(self._xyz)]
            self._hit = [np.concatenate(self._hit)]
            self._cell = [np.concatenate(self._cell)]
        t, (n_rows, n_cols) = self.tile, self.shape
        tiles = np.zeros((-(-n_rows // t), -(-n_cols // t)), bool)
        tiles[tuple((np.argwhere(due) // t).T)] = True
        # Due tiles that touch are coded together: one window, one call, more context.
        groups, _ = ndimage.label(tiles, structure=np.ones((3, 3), bool))
        cell_r, cell_c = np.divmod(self._cell[0], n_cols)
        out = []
        for label, (rows, cols) in enumerate(ndimage.find_objects(groups), start=1):
            r0, r1 = rows.start * t, min(rows.stop * t, n_rows)
            c0, c1 = cols.start * t, min(cols.stop * t, n_cols)
            member = np.kron(groups[rows, cols] == label, np.ones((t, t), bool))
            member = member[: r1 - r0, : c1 - c0]
            fused = self._fuse_window(r0, r1, c0, c1, member, cell_r, cell_c)
            if fused is not None:
                out.append(fused)
            block = (slice(r0, r1), slice(c0, c1))
            self._dirty[block][member] = False
            self._annotated[block][member] = self.points[block][member]
        return out

    def _fuse_window(self, r0, r1, c0, c1, member, cell_r, cell_c):
        m, (n_rows, n_cols) = self.margin, self.shape
        wr0, wr1 = max(r0 - m, 0), min(r1 + m, n_rows)
        wc0, wc1 = max(c0 - m, 0), min(c1 + m, n_cols)
        take = (cell_r >= wr0) & (cell_r < wr1) & (cell_c >= wc0) & (cell_c < wc1)
        if np.count_nonzero(take) < self.config.min_ground_points:
            return None
        w, h = self.world, self.h
        extent = World(
            np.zeros(((wr1 - wr0) * self.k, (wc1 - wc0) * self.k)),
            resolution=w.resolution,
            origin=(w.origin[0] + wc0 * h, w.origin[1] + wr0 * h),
            world_id=w.world_id,
            crs=w.crs,
        )
        cloud = PointCloud(self._xyz[0][take], self._hit[0][take], w.crs)
        ceiling = None
        if self.ceiling is not None:
            ceiling = self.ceiling[wr0 * self.kp : wr1 * self.kp, wc0 * self.kp : wc1 * self.kp]
        try:
            annotations, report = annotate_cloud(
                cloud,
                extent,
                h,
                self.config,
                self.slope_scale,
                where="the fused scans",
                ceiling=ceiling,
            )
        except InputError:  # no cell of the window holds enough ground returns yet
            return None
        inner = np.zeros((wr1 - wr0, wc1 - wc0), bool)
        inner[r0 - wr0 : r1 - wr0, c0 - wc0 : c1 - wc0] = member
        write = inner & ~report.sparse
        window = (slice(wr0, wr1), slice(wc0, wc1))
        for name in ARRAY_FIELDS:
            self.fields[name][window][write] = getattr(annotations, name)[write]
        self.known[window] |= write
        return window, annotations, write

    def annotations(self) -> Annotations:
        """The whole map's annotations: the sensed ones where known, flat and empty elsewhere."""
        return Annotations(
            **self.fields,
            cell_size=self.h,
            origin=self.world.origin,
            world_id=self.world.world_id,
            slope_scale=self.slope_scale,
        )


@dataclass(frozen=True, eq=False)
class NavResult:
    """The outcome of :func:`navigate`."""

    rollout: Any
    """The :class:`sim.rollout.Rollout` of the whole drive."""
    scans: int
    """Scans made."""
    replans: int
    """Searches run (replannings that could not keep the route)."""
    switches: int
    """New paths handed to the local planner and the follower (the first one included)."""
    seen: float
    """Share of the map's cells known at the end, in [0, 1]."""
    timings: dict[str, float]
    """Wall seconds of ``scan``, ``fuse`` (annotations and learned cost), ``plan`` (search,
    local planner, smoothing) and ``total`` (the whole call, physics included)."""
    history: dict[str, np.ndarray]
    """At each replanning: ``t (N,)`` s, ``pose (N, 2)`` m, ``known (N, R, C)`` bool,
    ``cost (N, R, C)`` per metre (the priced map), ``route (N,)`` object arrays of ``(K, 2)``
    polylines (the global path from then on)."""

    def to_json(self) -> dict:
        """JSON-safe summary (no history, no trace)."""
        return {
            **self.rollout.to_json(),
            "scans": self.scans,
            "replans": self.replans,
            "switches": self.switches,
            "seen": self.seen,
            "timings": dict(self.timings),
        }


class _Navigator:
    """The replanning hook of one navigation (module docstring, 1-4)."""

    def __init__(self, world, model, goal_xy, config: NavConfig, drive: DriveConfig, seed: int):
        from sim.lidar import MastScanner
        from sim.rollout import world_fields

        self.world, self.model, self.cfg, self.drive = world, model, config, drive
        self.goal = np.asarray(goal_xy, dtype=np.float64)
        self.h = model.cell_size
        self.timings = {"scan": 0.0, "fuse": 0.0, "plan": 0.0}
        started = time.perf_counter()
        lidar = replace(config.lidar, max_range=config.sensor_range, seed=seed)
        self.scanner = MastScanner(world, lidar)
        self.map = SensedMap(
            world,
            self.h,
            model.slope_scale,
            config.sensed,
            config.margin,
            config.tile,
            config.refresh,
            config.free_space == "carve",
        )
        self.timings["scan"] += time.perf_counter() - started
        started = time.perf_counter()
        self.prior = config.unknown_cost * prior_cost(model)
        self.truth = None if config.perception == "sensed" else model.world_cost(world)
        self.cost = np.full(self.map.shape, self.prior)
        self.blocked = np.zeros(self.map.shape, bool)  # known cells steeper than lethal_slope
        # the local planner's obstacle cost, shared with the drive (computed once per world)
        self.fine = world_fields(world, drive)[1]
        self.timings["plan"] += time.perf_counter() - started
        self.goal_cell = tuple(int(v) for v in xy_to_cells(self.goal, self.h, world.origin))
        self.route: np.ndarray | None = None
        self.polyline: np.ndarray | None = None  # the global path handed over last
        self.changed = True
        self.next_scan = self.next_replan = 0.0
        self.scans = self.replans = self.switches = 0
        self.history: dict[str, list] = {"t": [], "pose": [], "known": [], "cost": [], "route": []}

    @property
    def period(self) -> float:
        return min(self.cfg.scan_period, self.cfg.replan_period)

    def _scan(self, xy: np.ndarray) -> None:
        started = time.perf_counter()
        self.map.add(*self.scanner.scan(xy), self.scanner.station(xy))
        self.scans += 1
        self.timings["scan"] += time.perf_counter() - started

    def _fuse(self) -> None:
        started = time.perf_counter()
        for window, coded, write in self.map.fuse():
            if write.any():
                if self.truth is None:
                    cost = self.model.annotations_cost(coded)
                else:
                    cost = self.truth[window]
                view = self.cost[window]
                if not np.array_equal(view[write], cost[write]):
                    view[write] = cost[write]
                    self.changed = True
                if self.cfg.lethal_slope is not None:
                    steep = coded.slope > math.radians(self.cfg.lethal_slope)
                    view = self.blocked[window]
                    if not np.array_equal(view[write], steep[write]):
                        view[write] = steep[write]
                        self.changed = True
        self.timings["fuse"] += time.perf_counter() - started

    def _replan(self, t: float, xy: np.ndarray):
        started = time.perf_counter()
        kept = np.zeros((0, 2))
        if self.polyline is not None and self.cfg.commit_distance > 0:
            kept = _ahead(self.polyline, xy, self.cfg.commit_distance)
        if len(kept) and self._crosses_blocked(np.vstack([xy, kept])):
            kept = np.zeros((0, 2))  # no commitment onto ground now known to be lethal
        anchor = kept[-1] if len(kept) else xy
        here = tuple(int(v) for v in xy_to_cells(anchor, self.h, self.world.origin))
        on_route = -1
        if self.route is not None:
            hits = np.flatnonzero((self.route == here).all(axis=1))
            on_route = int(hits[0]) if hits.size else -1
        new_path = None
        priced = self._priced(here)
        if self.changed or on_route < 0:
            self.replans += 1
            self.changed = False
            try:
                cells, total = plan(priced, here, self.goal_cell, self.h, heuristic=True)
            except (NoPathError, InputError):
                cells = None  # the robot's or the goal's cell priced impassable: keep going
            if cells is not None and on_route >= 0:
                # Hysteresis: keep the route unless the new one is clearly cheaper.
                rest = path_cost(priced, self.route[on_route:], self.h)
                if not total < (1.0 - self.cfg.switch_margin) * rest:
                    cells = None
            if cells is not None:
                self.route = cells
                centres = cells_to_polyline(cells, self.h, self.world.origin)[1:]
                xy_path = np.vstack([xy, kept, centres])
                xy_path[-1] = self.goal
                if len(xy_path) < 2 or np.hypot(*(xy_path[-1] - xy_path[0])) < 1e-9:
                    xy_path = np.vstack([xy, self.goal])
                new_path = self.polyline = xy_path
                self.switches += 1
        self.timings["plan"] += time.perf_counter() - started
        self.history["t"].append(t)
        self.history["pose"].append(np.array(xy, dtype=np.float64))
        self.history["known"].append(self.map.known.copy())
        self.history["cost"].append(priced.copy())
        if self.route is not None:
            route = cells_to_polyline(self.route, self.h, self.world.origin)
        else:  # no route yet: the straight line to the goal
            route = cells_to_xy(np.array([here, self.goal_cell]), self.h, self.world.origin)
        self.history["route"].append(route)
        return new_path

    def _crosses_blocked(self, polyline: np.ndarray, step: float = 0.5) -> bool:
        """Whether ``polyline`` (K, 2), sampled every ``step`` metres, enters a blocked cell
        other than the one it starts in."""
        if not self.blocked.any():
            return False
        a, b = polyline[:-1], polyline[1:]
        n = np.maximum(np.ceil(np.hypot(*(b - a).T) / step), 1).astype(np.int64)
        seg = np.repeat(np.arange(len(n)), n)
        u = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + 1) / n[seg]
        points = a[seg] + u[:, None] * (b - a)[seg]
        cells = xy_to_cells(points, self.h, self.world.origin)
        first = xy_to_cells(polyline[0], self.h, self.world.origin)
        away = np.any(cells != first, axis=1)
        return bool(self.blocked[cells[away, 0], cells[away, 1]].any())

    def _priced(self, here: tuple[int, int]) -> np.ndarray:
        """The map the search runs on: the cost, and ``inf`` on the cells steeper than
        ``lethal_slope`` except the robot's and the goal's own (it must leave the one and may
        enter the other)."""
        if not self.blocked.any():
            return self.cost
        priced = np.where(self.blocked, np.inf, self.cost)
        for cell in (here, self.goal_cell):
            priced[cell] = self.cost[cell]
        return priced

    def start(self, xy: np.ndarray) -> np.ndarray:
        """The first path (a polyline): scan, fuse and plan from the start, before it moves."""
        self._scan(xy)
        self._fuse()
        self.next_scan, self.next_replan = self.cfg.scan_period, self.cfg.replan_period
        path = self._replan(0.0, xy)
        if path is None:
            raise InputError("no route joins the start and the goal on the priced map")
        return path

    def __call__(self, t: float, x: float, y: float, yaw: float):
        xy = np.array([x, y])
        eps = 1e-9
        if t + eps >= self.next_scan:
            self._scan(xy)
            self.next_scan = t + self.cfg.scan_period
        if t + eps >= self.next_replan:
            from sim.rollout import prepare_path

            self.next_replan = t + self.cfg.replan_period
            self._fuse()
            xy_path = self._replan(t, xy)
            if xy_path is not None:
                started = time.perf_counter()
                path = prepare_path(self.world, xy_path, self.drive, self.fine)
                self.timings["plan"] += time.perf_counter() - started
                return path
        return None


def _ahead(polyline: np.ndarray, xy: np.ndarray, distance: float) -> np.ndarray:
    """The stretch of ``polyline`` (K, 2) from the point nearest ``xy`` to ``distance`` metres
    on (or its end), as points after that nearest point.

    >>> _ahead(np.array([[0.0, 0.0], [10.0, 0.0]]), np.array([2.0, 1.0]), 3.0).tolist()
    [[5.0, 0.0]]
    """
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    length = np.hypot(ab[:, 0], ab[:, 1])
    u = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.maximum(length**2, 1e-18), 0.0, 1.0)
    foot = a + u[:, None] * ab
    k = int(np.argmin(np.hypot(*(foot - xy).T)))
    arc = np.r_[0.0, np.cumsum(length)]
    s0 = arc[k] + u[k] * length[k]
    s1 = min(s0 + distance, arc[-1])
    inner = polyline[1:-1][(arc[1:-1] > s0) & (arc[1:-1] < s1)]
    end = np.array([np.interp(s1, arc, polyline[:, 0]), np.interp(s1, arc, polyline[:, 1])])
    return np.vstack([inner, end]) if s1 > s0 else np.zeros((0, 2))


@contextlib.contextmanager
def _one_torch_thread() -> Iterator[None]:
    """Run torch on one thread meanwhile: the model prices a few cells at a time, where a
    thread pool costs far more than it saves (50x on a busy 2-core machine)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _check_point(world: World, xy: object, name: str) -> np.ndarray:
    try:
        p = np.asarray(xy, dtype=np.float64).reshape(2)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a point (x, y) in metres, got {xy!r}") from None
    xmin, ymin, xmax, ymax = world.bounds
    if not (np.isfinite(p).all() and xmin <= p[0] < xmax and ymin <= p[1] < ymax):
        raise InputError(
            f"{name} ({p[0]:g}, {p[1]:g}) m lies outside the map: x must be in [{xmin:g}, "
            f"{xmax:g}) and y in [{ymin:g}, {ymax:g}) m"
        )
    return p


def navigate(
    world: World,
    model: Any,
    start_xy: np.ndarray,
    goal_xy: np.ndarray,
    config: NavConfig | None = None,
    drive_config: DriveConfig | None = None,
    seed: int = 0,
    scene: Any = None,
) -> NavResult:
    """Navigate from ``start_xy`` to ``goal_xy`` sensing as it goes (module docstring).

    Parameters
    ----------
    world : World
        The ground truth the robot drives in and its LiDAR sees; never read by the planner.
    model : CostModel
        The learned cost (``cell_size``, ``slope_scale``, ``annotations_cost``).
    start_xy, goal_xy : (2,) float64, metres
        Inside the map.
    config : NavConfig, optional
    drive_config : DriveConfig, optional
    seed : int
        Seed of the LiDAR's draws (and of the scene's loose rocks when ``scene`` is None).
    scene : mujoco.MjModel, optional
        The scene of ``world`` (:func:`sim.scene.build_scene`), to reuse.

    Returns
    -------
    NavResult

    Raises
    ------
    InputError
        If a point lies off the map, or a period is faster than the control rate.
    """
    from sim.rollout import drive

    config = NavConfig() if config is None else config
    drive_config = DriveConfig() if drive_config is None else drive_config
    if not isinstance(config, NavConfig):
        raise InputError(f"config must be a NavConfig, got {type(config).__name__}")
    config.check_rates(drive_config)
    start = _check_point(world, start_xy, "start")
    goal = _check_point(world, goal_xy, "goal")
    started = time.perf_counter()
    with _one_torch_thread():
        nav = _Navigator(world, model, goal, config, drive_config, seed)
        first = nav.start(start)
        rollout = drive(
            world,
            first,
            drive_config,
            seed=seed,
            scene=scene,
            replan=nav,
            replan_period=nav.period,
        )
    timings = {**nav.timings, "total": time.perf_counter() - started}
    hist = nav.history
    route = np.empty(len(hist["route"]), dtype=object)
    route[:] = hist["route"]
    history = {
        "t": np.array(hist["t"]),
        "pose": np.array(hist["pose"]).reshape(-1, 2),
        "known": np.array(hist["known"]),
        "cost": np.array(hist["cost"]),
        "route": route,
    }
    return NavResult(
        rollout=rollout,
        scans=nav.scans,
        replans=nav.replans,
        switches=nav.switches,
        seen=float(nav.map.known.mean()),
        timings=timings,
        history=history,
    )


def full_map_plan(world: World, model: Any, start_xy: np.ndarray, goal_xy: np.ndarray):
    """The path planned once on the model's cost of the whole map (what a plain rollout
    follows): ``(K, 2)`` float64 metres from ``start_xy`` to ``goal_xy`` through the centres of
    the planned cells. Raises :class:`~learch.errors.NoPathError` when none exists."""
    start = _check_point(world, start_xy, "start")
    goal = _check_point(world, goal_xy, "goal")
    h = model.cell_size
    cost = np.asarray(model.world_cost(world), dtype=np.float64)
    cells, _ = plan(
        cost, xy_to_cells(start, h, world.origin), xy_to_cells(goal, h, world.origin), h
    )
    xy = cells_to_polyline(cells, h, world.origin)
    xy[0], xy[-1] = start, goal
    return xy if len(xy) >= 2 else np.vstack([start, goal])
