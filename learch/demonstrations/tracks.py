"""Demonstration tracks: the :class:`Demo` record, and GeoJSON / CSV files of tracks.

Demonstrations are GeoJSON ``FeatureCollection`` s of ``LineString`` s in map metres ``(x, y)``,
one feature per demonstration, with ``world_id`` (and, when known, the ``start`` and ``goal``
cells as ``[row, col]``, and, for a recorded track, the UTC time of each point as ``times``, a
list of ISO-8601 strings) in its properties. CSV files hold one track each, one ``x,y`` row per
point (an ``x,y`` header is allowed). Every imported track is validated (:func:`check_track`):
at least two finite points, inside the map, and continuous: consecutive points at most
``max_gap_m`` apart, so that, once each segment is densified to cell-diagonal steps, no jump is
longer than a cell diagonal. Errors name the file and the feature index (or the CSV row).
Synthetic demonstrations come from :mod:`learch.demonstrations.expert`; GPS tracks (GPX) are
read and written by :mod:`learch.demonstrations.gpx`.
"""

from __future__ import annotations

import datetime
import math
import numbers
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from learch.checks import check_polyline, check_unique_ids, shown
from learch.errors import FormatError, InputError
from learch.fileio import read_json, write_json
from learch.grid import check_cell_size, check_cells
from learch.planning.paths import polyline_to_cells
from learch.terrain.cells import cell_grid
from learch.world.world import World

__all__ = [
    "DEMOS_FORMAT",
    "Demo",
    "check_track",
    "demo_cells",
    "load_csv",
    "load_geojson",
    "max_gap",
    "save_geojson",
]

DEMOS_FORMAT = "roughnav.demos"
DEMOS_VERSION = 1
_NUMBER = re.compile(
    r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)", re.IGNORECASE | re.ASCII
)
"""A number in a CSV row: decimal digits, optionally signed and with an exponent (NaN and
infinity are read, then refused as such by :func:`check_track`)."""


@dataclass(frozen=True, eq=False)
class Demo:
    """One demonstrated path on one world."""

    world_id: str
    """Id of the :class:`~learch.world.world.World` the path was walked on."""
    xy: np.ndarray
    """(K, 2) float64, the track ``(x, y)`` in map metres, K >= 2, read-only."""
    start: tuple[int, int] | None = None
    """``(row, col)`` start cell on the expert's grid, when known."""
    goal: tuple[int, int] | None = None
    """``(row, col)`` goal cell on the expert's grid, when known."""
    times: np.ndarray | None = None
    """(K,) ``datetime64[us]``, the UTC time of each point, non-decreasing, read-only; None
    when the track has no times (every planned or drawn track)."""

    def __post_init__(self) -> None:
        xy = check_polyline(self.xy, "Demo.xy", min_points=2)
        xy.setflags(write=False)
        object.__setattr__(self, "xy", xy)
        if not isinstance(self.world_id, str):
            raise InputError(f"Demo.world_id must be a string, got {shown(self.world_id)}")
        for name in ("start", "goal"):
            value = getattr(self, name)
            if value is not None:
                (cell,) = check_cells([value], f"Demo.{name}")
                object.__setattr__(self, name, (int(cell[0]), int(cell[1])))
        if self.times is not None:
            object.__setattr__(self, "times", _check_times(self.times, len(xy), "Demo.times"))

    def cells(
        self, cell_size: float, origin: tuple[float, float], shape: tuple[int, int] | None = None
    ) -> np.ndarray:
        """The track rasterised to an 8-connected ``(M, 2)`` grid path (see polyline_to_cells)."""
        return polyline_to_cells(self.xy, cell_size, origin, shape)


def _check_times(value: object, k: int, name: str) -> np.ndarray:
    """Point times: ``(k,)`` datetime64 without NaT, non-decreasing, as read-only ``[us]``."""
    times = np.asarray(value)
    if times.dtype.kind != "M" or times.shape != (k,):
        raise InputError(
            f"{name} must be a ({k},) datetime64 array (one UTC time per point), got "
            f"{times.dtype} of shape {times.shape}"
        )
    times = times.astype("datetime64[us]")
    if np.isnat(times).any():
        raise InputError(f"{name}: point {int(np.flatnonzero(np.isnat(times))[0])} has no time")
    back = np.flatnonzero(np.diff(times) < np.timedelta64(0, "us"))
    if back.size:
        i = int(back[0]) + 1
        raise InputError(
            f"{name}: point {i} at {times[i]} is earlier than point {i - 1} at {times[i - 1]}; "
            "the times must not decrease along the track"
        )
    times.setflags(write=False)
    return times


def _iso_times(times: np.ndarray) -> list[str]:
    """UTC ISO-8601 strings, to the microsecond where needed: ``2024-05-01T10:00:00.5Z``."""
    return np.datetime_as_string(times, unit="auto", timezone="UTC").tolist()


def _read_times(value: object, k: int, where: str) -> np.ndarray | None:
    """The ``times`` property: None, or ``k`` ISO-8601 strings (no UTC offset: read as UTC)."""
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != k:
        raise InputError(
            f"{where}: property times must be a list of {k} ISO-8601 strings (one per point), "
            f"got {shown(value)}"
        )
    parsed = []
    for i, text in enumerate(value):
        try:
            if not isinstance(text, str):
                raise ValueError
            t = datetime.datetime.fromisoformat(text)
            if t.tzinfo is not None:
                t = t.astimezone(datetime.UTC).replace(tzinfo=None)
        except (ValueError, OverflowError):
            raise InputError(
                f"{where}: property times: point {i}: expected an ISO-8601 time such as "
                f"'2024-05-01T10:00:00Z', got {shown(text)}"
            ) from None
        parsed.append(np.datetime64(t, "us"))
    return _check_times(np.array(parsed, dtype="datetime64[us]"), k, f"{where}: property times")


def _max_gap(value: object) -> float:
    """``max_gap_m``: a number of metres > 0, or infinity for no limit."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not value > 0:
        raise InputError(f"max_gap_m must be a number > 0 m (inf: no limit), got {value!r}")
    return float(value)


def max_gap(cell_size: float = 4.0, max_gap_m: float | None = None) -> float:
    """The continuity limit of :func:`check_track`, metres: ``max_gap_m`` checked, or by
    default 3 diagonals of a ``cell_size`` cell.

    >>> round(max_gap(4.0), 3), max_gap(4.0, 10)
    (16.971, 10.0)
    """
    h = check_cell_size(cell_size)
    return 3.0 * math.sqrt(2.0) * h if max_gap_m is None else _max_gap(max_gap_m)


def check_track(
    xy: np.ndarray,
    where: str,
    bounds: tuple[float, float, float, float] | None = None,
    cell_size: float = 4.0,
    max_gap_m: float | None = None,
) -> np.ndarray:
    """Validate an imported track and return it as ``(K, 2)`` float64 metres.

    Parameters
    ----------
    xy : (K, 2) array_like
    where : str
        Names the track in error messages, e.g. ``"demos.geojson: feature 3"``.
    bounds : (xmin, ymin, xmax, ymax), optional
        The map; points must satisfy ``xmin <= x < xmax`` and ``ymin <= y < ymax``.
    cell_size : float
        The grid the track will be rasterised on, metres.
    max_gap_m : float, optional
        Longest allowed distance between consecutive points (default: 3 cell diagonals).

    Raises
    ------
    InputError
        Naming ``where``, the point index, the bad value and the allowed range.
    """
    gap = max_gap(cell_size, max_gap_m)
    xy = check_polyline(xy, where, min_points=2)
    if bounds is not None:
        x0, y0, x1, y1 = bounds
        out = np.flatnonzero(
            (xy[:, 0] < x0) | (xy[:, 0] >= x1) | (xy[:, 1] < y0) | (xy[:, 1] >= y1)
        )
        if out.size:
            i = int(out[0])
            raise InputError(
                f"{where}: point {i} ({xy[i, 0]:g}, {xy[i, 1]:g}) m lies outside the map "
                f"x in [{x0:g}, {x1:g}), y in [{y0:g}, {y1:g})"
            )
    with np.errstate(over="ignore"):  # points 1e308 m apart: an infinite gap, refused below
        seg = np.hypot(*np.diff(xy, axis=0).T)
    jump = np.flatnonzero(seg > gap)
    if jump.size:
        i = int(jump[0])
        raise InputError(
            f"{where}: points {i} and {i + 1} are {seg[i]:.2f} m apart, more than max_gap_m = "
            f"{gap:.2f} m; the points must be in order along a continuous track"
        )
    if seg.sum() == 0:
        raise InputError(f"{where}: all {len(xy)} points coincide; a track must have length > 0")
    return xy


def save_geojson(demos: Sequence[Demo], path: str | os.PathLike, crs: str | None = None) -> None:
    """Atomically write ``demos`` as a GeoJSON FeatureCollection of LineStrings in map metres.

    ``crs``, the worlds' :attr:`~learch.world.world.World.crs`, is written as the collection's
    old-style (GeoJSON 2008) ``crs`` member that GIS tools read: ``{"type": "name",
    "properties": {"name": "urn:ogc:def:crs:EPSG::32614"}}`` for ``"EPSG:32614"``, the WKT
    itself otherwise.
    """
    if len(demos) == 0:
        raise InputError(f"{path}: no demonstrations to write")
    features = []
    for demo in demos:
        props: dict = {"world_id": demo.world_id}
        if demo.start is not None:
            props["start"] = list(demo.start)
        if demo.goal is not None:
            props["goal"] = list(demo.goal)
        if demo.times is not None:
            props["times"] = _iso_times(demo.times)
        geometry = {"type": "LineString", "coordinates": demo.xy.tolist()}
        features.append({"type": "Feature", "geometry": geometry, "properties": props})
    collection = {
        "type": "FeatureCollection",
        "format": DEMOS_FORMAT,
        "version": DEMOS_VERSION,
        "units": "m",
        "features": features,
    }
    if crs is not None:
        code = re.fullmatch(r"EPSG:(\d+)", crs)
        name = f"urn:ogc:def:crs:EPSG::{code.group(1)}" if code else crs
        collection["crs"] = {"type": "name", "properties": {"name": name}}
    write_json(path, collection)


def _file_crs(data: dict, path: str | os.PathLike) -> str | None:
    """The CRS a file's ``crs`` member names (``"EPSG:n"`` for an EPSG URN), or None."""
    member = data.get("crs")
    if member is None:
        return None
    name = member.get("properties", {}).get("name") if isinstance(member, dict) else None
    if not isinstance(name, str) or not name.strip():
        raise FormatError(f"{path}: field crs: expected a named CRS, got {shown(member)}")
    code = re.fullmatch(r"(?:urn:ogc:def:crs:)?EPSG:(?:[^:]*:)?(\d+)", name.strip(), re.IGNORECASE)
    return f"EPSG:{code.group(1)}" if code else name


def _worlds_by_id(world: World | Sequence[World] | None) -> dict[str, World] | None:
    if world is None:
        return None
    worlds = [world] if isinstance(world, World) else list(world)
    ids = check_unique_ids([w.world_id for w in worlds], "worlds")
    return dict(zip(ids, worlds, strict=True))


def _cell(value, where: str, name: str) -> tuple[int, int] | None:
    if value is None:
        return None
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        raise InputError(
            f"{where}: property {name} must be [row, col] integers, got {shown(value)}"
        )
    return (value[0], value[1])


def load_geojson(
    path: str | os.PathLike,
    world: World | Sequence[World] | None = None,
    *,
    cell_size: float = 4.0,
    max_gap_m: float | None = None,
) -> list[Demo]:
    """Read and validate demonstrations from a GeoJSON file (see the module docstring).

    Parameters
    ----------
    path : path-like
    world : World or sequence of World, optional
        When given, every feature's ``world_id`` must name one of them (a feature without one
        takes the id of a single world), and its points must lie inside that world's map.
    cell_size, max_gap_m
        As in :func:`check_track`.

    Returns
    -------
    list of Demo, in file order

    A file's ``crs`` member (see :func:`save_geojson`) must name the CRS of every given world
    that has one.

    Raises
    ------
    InputError, FormatError
        Naming the file and the feature index.
    """
    data = read_json(path)
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise FormatError(f"{path}: expected a GeoJSON FeatureCollection")
    version = data.get("version", DEMOS_VERSION)
    if isinstance(version, bool) or version != DEMOS_VERSION:
        raise FormatError(
            f"{path}: field version: unknown demonstrations format version "
            f"{data.get('version')!r} (this roughnav reads version {DEMOS_VERSION})"
        )
    features = data.get("features")
    if not isinstance(features, list) or not features:
        raise InputError(f"{path}: the file holds no demonstrations (no features)")
    worlds = _worlds_by_id(world)
    crs = _file_crs(data, path)
    demos = []
    for i, feature in enumerate(features):
        where = f"{path}: feature {i}"
        geometry = feature.get("geometry") if isinstance(feature, dict) else None
        if not isinstance(geometry, dict) or geometry.get("type") != "LineString":
            raise FormatError(f"{where}: geometry must be a LineString")
        coords = geometry.get("coordinates")
        if not isinstance(coords, list) or not all(
            isinstance(p, list) and len(p) in (2, 3) for p in coords
        ):
            raise FormatError(f"{where}: coordinates must be a list of [x, y] positions")
        number = next(
            (i for i, p in enumerate(coords) if not all(type(v) in (int, float) for v in p)), None
        )
        if number is not None:
            raise InputError(
                f"{where}: point {number}: coordinates must be numbers (metres), got "
                f"{shown(coords[number])}"
            )
        props = feature.get("properties")
        if props is None:
            props = {}
        if not isinstance(props, dict):
            raise InputError(
                f"{where}: properties must be an object, got {type(props).__name__} {shown(props)}"
            )
        wid = props.get("world_id")
        if wid is None and worlds is not None and len(worlds) == 1:
            wid = next(iter(worlds))
        if not isinstance(wid, str):
            raise InputError(f"{where}: property world_id must be a string, got {shown(wid)}")
        bounds = None
        if worlds is not None:
            if wid not in worlds:
                raise InputError(
                    f"{where}: world_id {wid!r} is not among the given worlds {sorted(worlds)}"
                )
            bounds = worlds[wid].bounds
            if crs is not None and worlds[wid].crs is not None and worlds[wid].crs != crs:
                raise InputError(
                    f"{where}: the file's coordinates are on {crs}, world {wid!r} on "
                    f"{worlds[wid].crs}"
                )
        xy = check_track([p[:2] for p in coords], where, bounds, cell_size, max_gap_m)
        start = _cell(props.get("start"), where, "start")
        goal = _cell(props.get("goal"), where, "goal")
        times = _read_times(props.get("times"), len(coords), where)
        demos.append(Demo(wid, xy, start, goal, times))
    return demos


def _read_csv(path: Path) -> np.ndarray:
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise FormatError(f"{path}: not a UTF-8 text file") from None
    rows = []
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text:
            continue
        parts = [p.strip() for p in text.split(",")]
        if not rows and [p.lower() for p in parts] == ["x", "y"]:
            continue
        try:
            if len(parts) != 2 or not all(_NUMBER.fullmatch(p) for p in parts):
                raise ValueError
            rows.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise FormatError(
                f"{path}: row {number}: expected two numbers x,y, got {line!r}"
            ) from None
    if not rows:
        raise InputError(f"{path}: empty file; expected one x,y row (metres) per point")
    return np.array(rows, dtype=np.float64)


def load_csv(
    paths: str | os.PathLike | Sequence[str | os.PathLike],
    world_id: str,
    world: World | None = None,
    *,
    cell_size: float = 4.0,
    max_gap_m: float | None = None,
) -> list[Demo]:
    """Read one demonstration per CSV file of ``x,y`` rows in map metres, validated.

    Parameters
    ----------
    paths : path-like or sequence of path-like
    world_id : str
        The world the tracks were walked on.
    world : World, optional
        When given, its id must equal ``world_id`` and points must lie inside its map.
    cell_size, max_gap_m
        As in :func:`check_track`.
    """
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    if world is not None and world.world_id != world_id:
        raise InputError(f"world_id {world_id!r} does not match the world's id {world.world_id!r}")
    bounds = None if world is None else world.bounds
    demos = []
    for p in paths:
        xy = check_track(_read_csv(Path(p)), f"{p}", bounds, cell_size, max_gap_m)
        demos.append(Demo(world_id, xy))
    return demos


def demo_cells(demo: Demo, world: World, cell_size: float = 4.0) -> np.ndarray:
    """``demo`` rasterised on the ``cell_size`` grid of ``world`` (an 8-connected grid path)."""
    _, rows, cols = cell_grid(world, cell_size)
    return polyline_to_cells(demo.xy, cell_size, world.origin, (rows, cols))
