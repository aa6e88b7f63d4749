"""Point clouds: the returns of a LiDAR scan, and their LAS 1.4 files.

A :class:`PointCloud` holds ``(N, 3)`` points in world coordinates (metres, the world's CRS and
origin) and, for simulated scans, the class of what each ray hit (:data:`HIT_CLASSES`). The hit
class is kept for evaluation only: :mod:`learch.terrain.sensed` never reads it.

LAS files (:func:`save_las`, :func:`load_las`; laspy, from the ``geo`` extra, imported only
here) are version 1.4, point format 6, with millimetre scales (a coarser power of ten for a
cloud wider than 2 km, as LAS stores int32 steps). Mapping:

- ``x, y, z``: the points, in the world's CRS (written as a WKT VLR when the world has one);
- ``classification``: 1 (ASPRS "unclassified") for every simulated point: the scan does not
  classify its returns;
- the extra dimension ``hit`` (uint8): :data:`HIT_UNKNOWN` 0, :data:`HIT_GROUND` 1,
  :data:`HIT_ROCK` 2, :data:`HIT_PLANT` 3. A file without it (a user's survey) reads as
  :data:`HIT_UNKNOWN`.

:func:`check_cloud` is the gate for a cloud a user brings to a world: it refuses one in another
CRS, one with no points over the map, or one too sparse for any cell's fit.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from learch.errors import FormatError, InputError
from learch.fileio import atomic_write
from learch.world.world import World

HIT_UNKNOWN = 0
"""Hit class of a point whose target is not known (a real survey)."""
HIT_GROUND = 1
"""Hit class of a return from the terrain."""
HIT_ROCK = 2
"""Hit class of a return from a rock."""
HIT_PLANT = 3
"""Hit class of a return from vegetation (canopy, stem or grass)."""
HIT_CLASSES = {"unknown": HIT_UNKNOWN, "ground": HIT_GROUND, "rock": HIT_ROCK, "plant": HIT_PLANT}
"""Hit class codes by name, as stored in the LAS extra dimension ``hit``."""
LAS_UNCLASSIFIED = 1
"""ASPRS classification written for every simulated point."""
LAS_SCALE = 0.001
"""Coordinate quantum of written LAS files up to 2 km across, metres."""
GEO_HINT = "pip install 'roughnav[geo]'"


@dataclass(frozen=True, eq=False)
class PointCloud:
    """LiDAR returns in world coordinates."""

    xyz: np.ndarray
    """(N, 3) float64, x east, y north, z up, metres."""
    hit: np.ndarray | None = None
    """(N,) uint8 hit class (:data:`HIT_CLASSES`), or None: all :data:`HIT_UNKNOWN`."""
    crs: str | None = None
    """CRS of the coordinates (authority code or WKT), None for plain map metres."""

    def __post_init__(self) -> None:
        xyz = np.asarray(self.xyz, dtype=np.float64)
        if xyz.ndim != 2 or xyz.shape[1] != 3:
            raise InputError(f"PointCloud.xyz must have shape (N, 3), got {xyz.shape}")
        if not np.isfinite(xyz).all():
            raise InputError("PointCloud.xyz must be finite")
        hit = np.zeros(len(xyz), np.uint8) if self.hit is None else np.asarray(self.hit)
        if hit.shape != (len(xyz),):
            raise InputError(f"PointCloud.hit must have shape ({len(xyz)},), got {hit.shape}")
        if hit.size and (hit.min() < 0 or hit.max() > max(HIT_CLASSES.values())):
            raise InputError(f"PointCloud.hit must hold codes of {sorted(HIT_CLASSES.values())}")
        xyz.setflags(write=False)
        hit = hit.astype(np.uint8)
        hit.setflags(write=False)
        object.__setattr__(self, "xyz", xyz)
        object.__setattr__(self, "hit", hit)

    def __len__(self) -> int:
        return len(self.xyz)

    def select(self, keep: np.ndarray) -> PointCloud:
        """The cloud of the points where the ``(N,)`` bool mask ``keep`` holds."""
        return PointCloud(self.xyz[keep], self.hit[keep], self.crs)


def _laspy():
    try:
        import laspy
    except ImportError:
        raise InputError(f"LAS files need the geo extra: {GEO_HINT}") from None
    return laspy


def _pyproj_crs(crs: str, where: str):
    try:
        import pyproj
    except ImportError:
        raise InputError(f"{where}: a CRS needs the geo extra: {GEO_HINT}") from None
    try:
        return pyproj.CRS.from_user_input(crs)
    except pyproj.exceptions.CRSError:
        raise InputError(f"{where}: unknown CRS {crs!r}") from None


def save_las(cloud: PointCloud, path: str | os.PathLike) -> None:
    """Atomically write ``cloud`` as a LAS 1.4 file (point format 6; mapping in the module doc).

    Raises
    ------
    InputError
        If laspy (or pyproj, for a cloud with a CRS) is missing, or the folder cannot be written.
    """
    laspy = _laspy()
    header = laspy.LasHeader(point_format=6, version="1.4")
    header.add_extra_dim(laspy.ExtraBytesParams(name="hit", type=np.uint8))
    low = np.floor(cloud.xyz.min(axis=0)) if len(cloud) else np.zeros(3)
    span = float(np.max(cloud.xyz.max(axis=0) - low)) if len(cloud) else 0.0
    # LAS stores int32 steps from the offset: millimetres reach 2 km, a coarser step farther
    scale = LAS_SCALE * 10 ** max(0, int(np.ceil(np.log10(max(span, 1.0) / 2.0e3))))
    header.scales = np.full(3, scale)
    header.offsets = low
    if cloud.crs is not None:
        header.add_crs(_pyproj_crs(cloud.crs, str(path)))
    las = laspy.LasData(header)
    las.x, las.y, las.z = cloud.xyz.T
    las.classification = np.full(len(cloud), LAS_UNCLASSIFIED, np.uint8)
    las.hit = cloud.hit
    with atomic_write(path) as handle:
        las.write(handle)


def load_las(path: str | os.PathLike) -> PointCloud:
    """Read a LAS or LAZ file into a :class:`PointCloud` (its CRS as WKT, when it has one).

    Raises
    ------
    InputError
        If the file is missing, or laspy is.
    FormatError
        If it is not a readable LAS/LAZ file, or its coordinates are not finite.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    laspy = _laspy()
    try:
        las = laspy.read(path)
    except Exception as exc:  # laspy raises several types for bad files and missing LAZ backends
        raise FormatError(f"{path}: not a readable LAS/LAZ file ({exc})") from None
    xyz = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)])
    names = set(las.point_format.extra_dimension_names)
    hit = np.asarray(las.hit, dtype=np.uint8) if "hit" in names else None
    try:
        crs = las.header.parse_crs()
    except Exception:
        crs = None
    try:
        return PointCloud(xyz, hit, None if crs is None else crs.to_wkt())
    except InputError as exc:
        raise FormatError(f"{path}: {exc}") from None


def same_crs(a: str | None, b: str | None, where: str) -> bool:
    """Whether two CRSs (authority codes or WKT; None is plain map metres) are the same."""
    if a is None or b is None:
        return a is None and b is None
    if a == b:
        return True
    return bool(_pyproj_crs(a, where).equals(_pyproj_crs(b, where), ignore_axis_order=True))


def check_cloud(cloud: PointCloud, world: World, minimum: int, where: str = "cloud") -> PointCloud:
    """The points of ``cloud`` over ``world``'s map, refused when they cannot code it.

    Parameters
    ----------
    cloud : PointCloud
    world : World
    minimum : int
        Fewest points over the map for any cell's fit.
    where : str
        Name of the cloud (its file) in the messages.

    Raises
    ------
    InputError
        If the cloud has another CRS than the world (a cloud without a CRS is taken to be in
        the world's), no points over the map, or fewer than ``minimum``.
    """
    if cloud.crs is not None and not same_crs(cloud.crs, world.crs, where):
        theirs = "no CRS" if world.crs is None else f"CRS {world.crs}"
        raise InputError(f"{where}: the cloud's CRS is not the world's ({theirs}); reproject it")
    xmin, ymin, xmax, ymax = world.bounds
    x, y = cloud.xyz[:, 0], cloud.xyz[:, 1]
    inside = (x >= xmin) & (x < xmax) & (y >= ymin) & (y < ymax)
    n = int(inside.sum())
    if n == 0:
        raise InputError(
            f"{where}: none of its {len(cloud)} points lies over the map "
            f"[{xmin:g}, {xmax:g}] x [{ymin:g}, {ymax:g}] m"
        )
    if n < minimum:
        raise InputError(f"{where}: {n} points over the map, fewer than the {minimum} of a fit")
    return cloud.select(inside)
