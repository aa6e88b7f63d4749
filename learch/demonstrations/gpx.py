"""GPS tracks in GPX: read into demonstrations on a georeferenced world, and written back.

Reading (:func:`load_gpx`)
    Every track point (``<trk>/<trkseg>/<trkpt>``) of one or more GPX 1.0 or 1.1 files is read:
    latitude and longitude on WGS 84, and the optional time. Waypoints and routes are not
    tracks and are not read; elevations are read but not kept (the world's own elevation is the
    ground). Each point is projected into the world's coordinate reference system
    (:attr:`learch.world.world.World.crs`, a projected CRS in metres) with a pyproj
    ``Transformer`` (``always_xy=True``: longitude first, easting first), so the tracks land
    on the world's ``x, y``. Times are UTC: a time without a zone is UTC (as GPX defines it) and
    one with an offset is converted. A segment whose points do not all carry a time keeps none.

Splitting
    A GPX segment is one stretch of recording. It is split further between consecutive points
    more than ``max_gap_s`` seconds apart (default 30 s: the receiver lost its fix, or the walker
    paused the log) or more than ``max_gap_m`` metres apart (default: the continuity limit of
    :func:`learch.demonstrations.tracks.check_track`, 3 cell diagonals, so that every piece is
    continuous by that check). Pieces of fewer than 2 points, and pieces whose points all
    coincide, are dropped. Every other piece becomes one :class:`~.tracks.Demo` with its
    times, validated by ``check_track`` (inside the map, continuous). What was split and
    dropped is returned in a :class:`GpxSummary`.

Refusals (:class:`learch.errors.InputError`, one line naming the file, track, segment and point)
    a world without a CRS, or with one that is not projected in metres; a missing, oversized,
    non-UTF-8 or invalid GPX (or another XML document); a file without track points (the
    message names the waypoints and routes it holds); a latitude or longitude out of range; a
    point outside the map, with its distance from the map and, when it also lies outside the
    CRS's area of use, the area that CRS covers (a track from another UTM zone or hemisphere).

Writing (:func:`save_gpx`)
    One ``<trk>`` per demonstration, named ``"<world_id> demonstration <i>"``, with one segment
    whose points are the demonstration's ``x, y`` projected back to latitude and longitude
    (written by gpxpy at full double precision) and, when the demonstration has times, their
    times (microseconds kept). Reading the file back gives the same ``x, y`` within floating
    point rounding (well under a millimetre) and the same times exactly.

gpxpy and pyproj come with the ``geo`` extra (``pip install 'roughnav[geo]'``) and are imported
only when a GPX file is read or written.
"""

from __future__ import annotations

import datetime
import itertools
import math
import numbers
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from learch.checks import MAX_DEMOS, shown
from learch.demonstrations.tracks import Demo, check_track, max_gap
from learch.errors import FormatError, InputError
from learch.fileio import write_text
from learch.world.world import World

__all__ = [
    "MAX_GPX_BYTES",
    "Dropped",
    "GpxSummary",
    "check_gaps",
    "load_gpx",
    "save_gpx",
    "world_crs",
]

MAX_GPX_BYTES = 16 * 2**20
"""Largest GPX file read: 16 MiB, about 150 000 track points (40 hours of logging at 1 Hz).
Parsed, a file takes about twelve times its size in memory."""
DEFAULT_MAX_GAP_S = 30.0
"""Default longest time between consecutive points of one piece, seconds."""
_WGS84 = "EPSG:4326"


def _geo():
    """gpxpy and pyproj, or the one-line error that says how to install them."""
    try:
        import gpxpy
        import gpxpy.gpx
        import pyproj
    except ImportError as exc:
        raise InputError(
            f"GPX tracks need the geo extra: pip install 'roughnav[geo]' ({exc.name} is missing)"
        ) from None
    return gpxpy, pyproj


@dataclass(frozen=True)
class Dropped:
    """A piece of a track left out of the demonstrations."""

    where: str
    """The file, track, segment and first point of the piece."""
    points: int
    """How many track points it had."""
    reason: str
    """Why it was dropped: ``"a single point"`` or ``"all its points coincide"``."""


@dataclass(frozen=True)
class GpxSummary:
    """What :func:`load_gpx` read, split and dropped."""

    files: int
    """GPX files read."""
    tracks: int
    """Tracks (``<trk>``) in them."""
    segments: int
    """Track segments (``<trkseg>``) in them."""
    points: int
    """Track points read."""
    demos: int
    """Pieces kept: the demonstrations returned."""
    kept_points: int
    """Track points in the demonstrations returned."""
    time_splits: int
    """Splits between points more than ``max_gap_s`` apart in time."""
    distance_splits: int
    """Splits between points more than ``max_gap_m`` apart (and not too far apart in time)."""
    max_gap_s: float
    """The time limit used, seconds."""
    max_gap_m: float
    """The distance limit used, metres."""
    dropped: tuple[Dropped, ...] = ()
    """The pieces left out, in file order."""
    untimed: tuple[str, ...] = ()
    """Segments that kept no times because some of their points have none (file, track,
    segment and how many points lack a time)."""

    def lines(self) -> list[str]:
        """The summary as lines of text, for a person to read."""
        out = [
            f"read {self.points} track points in {self.tracks} track(s), {self.segments} "
            f"segment(s), from {self.files} file(s)",
            f"split at {self.time_splits} time gap(s) over {self.max_gap_s:g} s and "
            f"{self.distance_splits} distance gap(s) over {self.max_gap_m:.2f} m",
            f"kept {self.demos} demonstration(s) of {self.kept_points} points; dropped "
            f"{len(self.dropped)} piece(s) of {sum(d.points for d in self.dropped)} points",
        ]
        out += [f"dropped {d.where}: {d.points} point(s), {d.reason}" for d in self.dropped]
        out += [f"no times kept for {where}" for where in self.untimed]
        return out


def world_crs(world: World):
    """The world's CRS as a ``pyproj.CRS``, checked to be projected with axes in metres.

    Raises
    ------
    InputError
        The world has no CRS (plain map metres), pyproj does not know it, or it is not
        projected in metres (a geographic CRS in degrees, a state plane in feet).
    """
    _, pyproj = _geo()
    name = f"world {world.world_id!r}"
    if world.crs is None:
        raise InputError(
            f"{name} has no crs (its x, y are plain map metres); GPS tracks need a world "
            "georeferenced in a projected CRS, such as one imported from a GeoTIFF DEM"
        )
    try:
        crs = pyproj.CRS.from_user_input(world.crs)
    except pyproj.exceptions.CRSError as exc:
        raise InputError(
            f"{name}: crs {shown(world.crs)} is not a CRS pyproj knows ({exc})"
        ) from None
    units = [axis.unit_name for axis in crs.axis_info[:2]]
    if not crs.is_projected or units != ["metre", "metre"]:
        raise InputError(
            f"{name}: crs {shown(world.crs)} ({crs.name}) is not a projected CRS in metres "
            f"(axis units {units}); its x, y must be metres east and north"
        )
    return crs


def check_gaps(
    cell_size: float = 4.0, max_gap_s: float = DEFAULT_MAX_GAP_S, max_gap_m: float | None = None
) -> tuple[float, float]:
    """The splitting limits of :func:`load_gpx` checked: ``(max_gap_s, max_gap_m)``, seconds
    and metres (``max_gap_m`` by default 3 diagonals of a ``cell_size`` cell).

    >>> check_gaps(4.0, 30, 10)
    (30.0, 10.0)
    """
    if isinstance(max_gap_s, bool) or not isinstance(max_gap_s, numbers.Real) or not max_gap_s > 0:
        raise InputError(f"max_gap_s must be a number > 0 s (inf: no limit), got {max_gap_s!r}")
    return float(max_gap_s), max_gap(cell_size, max_gap_m)


def _read_gpx(path: Path, gpxpy):
    """Parse one GPX file, refusing what is not one."""
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    size = path.stat().st_size
    if size > MAX_GPX_BYTES:
        raise InputError(
            f"{path}: {size} bytes, more than the {MAX_GPX_BYTES / 2**20:g} MiB a GPX file may have"
        )
    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FormatError(f"{path}: not a GPX file (not UTF-8 text: {exc.reason})") from None
    root = _root_tag(text)
    if root is None:
        raise FormatError(f"{path}: not a GPX file (not valid XML)")
    if root.rpartition("}")[2] != "gpx":
        raise FormatError(f"{path}: not a GPX file (the root element is <{root}>, not <gpx>)")
    try:
        return gpxpy.parse(text)
    except gpxpy.gpx.GPXException as exc:
        raise FormatError(f"{path}: not a valid GPX file ({exc})") from None


def _root_tag(text: str) -> str | None:
    """The tag of the first element of an XML document, or None when there is none."""
    parser = ET.XMLPullParser(events=("start",))
    try:
        for i in range(0, max(len(text), 1), 1 << 16):
            parser.feed(text[i : i + (1 << 16)])
            for _, element in parser.read_events():
                return element.tag
        parser.close()
    except ET.ParseError:
        return None
    return None


def _utc(t: datetime.datetime | None) -> np.datetime64:
    if t is None:
        return np.datetime64("NaT", "us")
    if t.tzinfo is not None and t.utcoffset() is not None:
        t = t.astimezone(datetime.UTC).replace(tzinfo=None)
    return np.datetime64(t.replace(tzinfo=None), "us")


@dataclass
class _Segment:
    where: str
    start: int
    stop: int


def _where(path: Path, track: int, name: str | None, segment: int) -> str:
    named = f" {name!r}" if name else ""
    return f"{path}: track {track}{named}, segment {segment}"


def _contents(gpx) -> str:
    """What a GPX without track points holds, for the refusal."""
    routes = sum(len(r.points) for r in gpx.routes)
    held = [
        f"{len(gpx.waypoints)} waypoint(s)" if gpx.waypoints else "",
        f"{len(gpx.routes)} route(s) of {routes} point(s)" if gpx.routes else "",
        f"{len(gpx.tracks)} empty track(s)" if gpx.tracks else "",
    ]
    held = [h for h in held if h]
    return "it holds " + " and ".join(held) if held else "it is empty"


def _outside(where: str, i: int, lonlat: np.ndarray, xy: np.ndarray, world: World, crs) -> str:
    """Why point ``i`` is refused: how far outside the map, and a hint when out of the CRS."""
    x0, y0, x1, y1 = world.bounds
    x, y = xy[i]
    lon, lat = lonlat[i]
    d = math.hypot(max(x0 - x, 0.0, x - x1), max(y0 - y, 0.0, y - y1))
    msg = (
        f"{where}: lat {lat:.6f}, lon {lon:.6f} lies {d:.1f} m outside the map of world "
        f"{world.world_id!r}: it projects to ({x:.1f}, {y:.1f}) m in {world.crs}, the map is x "
        f"in [{x0:.1f}, {x1:.1f}), y in [{y0:.1f}, {y1:.1f})"
    )
    area = crs.area_of_use
    if area is not None and not (area.west <= lon <= area.east and area.south <= lat <= area.north):
        msg += (
            f"; the point is outside the area of {crs.name} (lon {area.west:g} to {area.east:g}, "
            f"lat {area.south:g} to {area.north:g}): a track from another UTM zone or hemisphere?"
        )
    return msg


def load_gpx(
    paths: str | os.PathLike | Sequence[str | os.PathLike],
    world: World,
    *,
    cell_size: float = 4.0,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    max_gap_m: float | None = None,
) -> tuple[list[Demo], GpxSummary]:
    """Read the tracks of GPX files as demonstrations on ``world`` (see the module docstring).

    Parameters
    ----------
    paths : path-like or sequence of path-like
        GPX files, read in order.
    world : World
        The world the tracks were recorded on; its ``crs`` must be a projected CRS in metres.
    cell_size : float
        The grid the tracks will be rasterised on, metres (sets the default ``max_gap_m``).
    max_gap_s : float
        Split between consecutive points more than this apart in time, seconds (inf: never).
    max_gap_m : float, optional
        Split between consecutive points more than this apart, metres (default: 3 cell
        diagonals, the continuity limit of :func:`~.tracks.check_track`; inf: never).

    Returns
    -------
    demos : list of Demo
        One per kept piece (at least one), in file, track, segment and point order, with
        ``world_id`` the world's and ``times`` when every point of its segment has one.
    summary : GpxSummary

    Raises
    ------
    InputError, FormatError
        One line naming the file, the track, the segment and the point; also when every
        piece was dropped.
    """
    gpxpy, pyproj = _geo()
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError("no GPX files given")
    limit_s, limit_m = check_gaps(cell_size, max_gap_s, max_gap_m)
    crs = world_crs(world)
    lonlat: list[tuple[float, float]] = []
    times: list[np.datetime64] = []
    segments: list[_Segment] = []
    owner: list[int] = []  # the file of each point
    n_tracks = 0
    for f, path in enumerate(paths):
        gpx = _read_gpx(path, gpxpy)
        first = len(lonlat)
        for t, track in enumerate(gpx.tracks):
            for s, segment in enumerate(track.segments):
                where = _where(path, t, track.name, s)
                start = len(lonlat)
                for k, point in enumerate(segment.points):
                    lat, lon = point.latitude, point.longitude
                    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                        raise InputError(
                            f"{where}, point {k}: lat {lat!r}, lon {lon!r} is not a position "
                            "on Earth (latitude in [-90, 90], longitude in [-180, 180] degrees)"
                        )
                    try:
                        times.append(_utc(point.time))
                    except OverflowError:
                        raise InputError(
                            f"{where}, point {k}: time {point.time} lies outside the years 1 to "
                            "9999 once converted to UTC"
                        ) from None
                    lonlat.append((lon, lat))
                segments.append(_Segment(where, start, len(lonlat)))
        if len(lonlat) == first:
            raise InputError(
                f"{path}: no track points to read ({_contents(gpx)}); "
                "only tracks (<trk> with <trkpt>) become demonstrations"
            )
        owner += [f] * (len(lonlat) - first)
        n_tracks += len(gpx.tracks)
    ll = np.array(lonlat, dtype=np.float64)
    stamps = np.array(times, dtype="datetime64[us]")
    to_world = pyproj.Transformer.from_crs(_WGS84, crs, always_xy=True)
    xy = np.column_stack(to_world.transform(ll[:, 0], ll[:, 1]))
    x0, y0, x1, y1 = world.bounds
    bad = ~np.isfinite(xy).all(axis=1)
    bad |= (xy[:, 0] < x0) | (xy[:, 0] >= x1) | (xy[:, 1] < y0) | (xy[:, 1] >= y1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        seg = next(s for s in segments if s.start <= i < s.stop)
        where = f"{seg.where}, point {i - seg.start}"
        if not np.isfinite(xy[i]).all():
            raise InputError(
                f"{where}: lat {ll[i, 1]:.6f}, lon {ll[i, 0]:.6f} cannot be projected into "
                f"{world.crs} ({crs.name})"
            )
        in_file = np.asarray(owner) == owner[i]
        raise InputError(
            f"{_outside(where, i, ll, xy, world, crs)}; {int(bad[in_file].sum())} of "
            f"{int(in_file.sum())} points of the file lie outside"
        )

    demos: list[Demo] = []
    dropped: list[Dropped] = []
    untimed: list[str] = []
    splits = {"time": 0, "distance": 0}
    for seg in segments:
        pxy = xy[seg.start : seg.stop]
        pt = stamps[seg.start : seg.stop]
        n = len(pxy)
        if n == 0:
            continue
        missing = int(np.isnat(pt).sum())
        if missing:
            if missing < n:
                untimed.append(f"{seg.where} ({missing} of {n} points have no time)")
            pt = None
        breaks = np.zeros(max(n - 1, 0), dtype=bool)
        if pt is not None:
            dt = np.diff(pt) / np.timedelta64(1, "s")
            back = np.flatnonzero(dt < 0)
            if back.size:
                k = int(back[0]) + 1
                raise InputError(
                    f"{seg.where}, point {k}: its time {pt[k]}Z is earlier than the time "
                    f"{pt[k - 1]}Z of point {k - 1}; track points must be in time order"
                )
            breaks = dt > limit_s
            splits["time"] += int(breaks.sum())
        with np.errstate(over="ignore"):
            far = np.hypot(*np.diff(pxy, axis=0).T) > limit_m
        splits["distance"] += int((far & ~breaks).sum())
        edges = [0, *(np.flatnonzero(breaks | far) + 1).tolist(), n]
        for a, b in itertools.pairwise(edges):
            where = f"{seg.where}, point {a}"
            if b - a < 2:
                dropped.append(Dropped(where, b - a, "a single point"))
                continue
            piece = pxy[a:b]
            if not np.any(piece != piece[0]):
                dropped.append(Dropped(where, b - a, "all its points coincide"))
                continue
            if len(demos) == MAX_DEMOS:
                raise InputError(
                    f"{seg.where}: more than {MAX_DEMOS} pieces; split the files or raise "
                    "max_gap_s / max_gap_m"
                )
            checked = check_track(
                piece, f"{seg.where}, points {a} to {b - 1}", world.bounds, cell_size, limit_m
            )
            demos.append(Demo(world.world_id, checked, times=None if pt is None else pt[a:b]))
    if not demos:
        first = dropped[0]
        raise InputError(
            f"no piece of the tracks has 2 or more distinct points: all {len(dropped)} were "
            f"dropped (the first, {first.where}: {first.reason}); with fewer splits, raise "
            f"max_gap_s ({limit_s:g} s) or max_gap_m ({limit_m:.2f} m)"
        )
    summary = GpxSummary(
        files=len(paths),
        tracks=n_tracks,
        segments=len(segments),
        points=len(ll),
        demos=len(demos),
        kept_points=sum(len(d.xy) for d in demos),
        time_splits=splits["time"],
        distance_splits=splits["distance"],
        max_gap_s=limit_s,
        max_gap_m=limit_m,
        dropped=tuple(dropped),
        untimed=tuple(untimed),
    )
    return demos, summary


def save_gpx(demos: Sequence[Demo], world: World, path: str | os.PathLike) -> None:
    """Atomically write ``demos`` as a GPX 1.1 file, one ``<trk>`` per demonstration.

    Parameters
    ----------
    demos : sequence of Demo
        Demonstrations on ``world`` (their ``world_id`` must be its id).
    world : World
        Gives the CRS the ``x, y`` are projected from (see :func:`world_crs`).
    path : path-like
        The ``.gpx`` file written.

    Raises
    ------
    InputError
        No demonstrations, a demonstration on another world, a world without a projected CRS,
        or a point that cannot be projected back to latitude and longitude.
    """
    gpxpy, pyproj = _geo()
    if len(demos) == 0:
        raise InputError(f"{path}: no demonstrations to write")
    crs = world_crs(world)
    for i, demo in enumerate(demos):
        if demo.world_id != world.world_id:
            raise InputError(
                f"demonstration {i} is on world {demo.world_id!r}, not on the given world "
                f"{world.world_id!r}"
            )
    to_wgs84 = pyproj.Transformer.from_crs(crs, _WGS84, always_xy=True)
    gpx = gpxpy.gpx.GPX()
    gpx.creator = "roughnav"
    gpx.name = f"{world.world_id} demonstrations"
    for i, demo in enumerate(demos):
        lon, lat = to_wgs84.transform(demo.xy[:, 0], demo.xy[:, 1])
        lon, lat = np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64)
        bad = np.flatnonzero(~(np.isfinite(lon) & np.isfinite(lat)))
        if bad.size:
            k = int(bad[0])
            raise InputError(
                f"demonstration {i}, point {k}: ({demo.xy[k, 0]:g}, {demo.xy[k, 1]:g}) m cannot "
                f"be projected from {world.crs} to latitude and longitude"
            )
        stamps = [None] * len(lon)
        if demo.times is not None:
            stamps = [t.replace(tzinfo=datetime.UTC) for t in demo.times.astype(datetime.datetime)]
        segment = gpxpy.gpx.GPXTrackSegment()
        segment.points = [
            gpxpy.gpx.GPXTrackPoint(float(a), float(o), time=t)
            for a, o, t in zip(lat, lon, stamps, strict=True)
        ]
        track = gpxpy.gpx.GPXTrack(name=f"{demo.world_id} demonstration {i}", number=i)
        track.segments.append(segment)
        gpx.tracks.append(track)
    write_text(path, gpx.to_xml(version="1.1"))
