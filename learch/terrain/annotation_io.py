"""Annotated maps from other sources: the codes a person paints, on a world's cell grid.

The paper's input is a map coded by hand, cell by cell. Whatever the source, a reader here
returns the same :class:`CellCodes`: per-cell grids on the cell grid of a world
(:func:`learch.terrain.cells.cell_grid`: ``R x C`` cells of ``cell_size``, row 0 south), which
:func:`learch.world.realize.realize` turns into rocks, plants and grass. The sources:

- an ``.npz`` grid (:func:`read_codes_npz`): an annotations file
  (:func:`learch.terrain.annotate.save_annotations`), or plain arrays named ``vegetation``,
  ``rubble`` and optionally ``rock_size`` and ``plant_height``, of ``(R, C)``, row 0 south;
- painted layers (:func:`read_layers`), one lossless 8-bit grey PNG or TIFF per code
  (:data:`LAYER_CODES`), painted north-up over the aerial image: row 0 of the image is the
  northern edge, so the rows are flipped. ``vegetation = value / 255`` and
  ``rubble = value >= 128``. A layer of ``n R x n C`` pixels (``n`` a whole number) is averaged
  over each cell's ``n x n`` pixels first (rubble: the mean value >= 128). A code without a
  layer is 0 everywhere;
- GeoJSON polygons (:func:`read_geojson`): a FeatureCollection of Polygon and MultiPolygon
  features in world coordinates (the world's CRS, or map metres; nothing is reprojected), with
  properties ``vegetation`` (0..1), ``rubble`` (true/false or 0/1) and optionally
  ``rock_size`` and ``plant_height`` (m, > 0). A cell takes a feature's codes when its *centre*
  lies inside the polygon (even-odd rule over the rings, so holes are holes); features are laid
  down in file order, a later one over an earlier one, and a property a feature does not give
  leaves its cells as they were. A cell no feature covers is bare: vegetation 0, no rubble.

``rock_size`` is the base diameter (m) of the rocks of a rubble cell and ``plant_height`` the
height (m) of the plants of a vegetated cell; NaN means not given (the realiser's default rock,
grass only).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from learch.errors import FormatError, InputError
from learch.fileio import load_npz, read_json
from learch.terrain.cells import cell_grid
from learch.world.world import World

__all__ = [
    "LAYER_CODES",
    "CellCodes",
    "codes_from_annotations",
    "load_codes",
    "polygon_mask",
    "read_codes_npz",
    "read_geojson",
    "read_layers",
]

LAYER_CODES = ("vegetation", "rubble")
"""The codes a painted layer can carry, named by ``--layer CODE=FILE``."""
RUBBLE_GREY = 128
"""8-bit grey value from which a painted rubble pixel (or cell mean) is rubble."""
_OPTIONAL = ("rock_size", "plant_height")


@dataclass(frozen=True, eq=False)
class CellCodes:
    """The codes of every cell of a grid; ``(R, C)`` float64 arrays, row 0 south, read-only."""

    vegetation: np.ndarray
    """Vegetation density in [0, 1]."""
    rubble: np.ndarray
    """Rubble present: 0.0 or 1.0."""
    rock_size: np.ndarray | None = None
    """Base diameter of the cell's rocks, m (> 0), NaN where not given; None: nowhere given."""
    plant_height: np.ndarray | None = None
    """Height of the cell's plants, m (> 0), NaN where not given (grass only); None: nowhere."""

    def __post_init__(self) -> None:
        shape = np.shape(self.vegetation)
        for name in ("vegetation", "rubble", *_OPTIONAL):
            raw = getattr(self, name)
            if raw is None:
                raw = np.full(shape, np.nan)
            try:
                value = np.array(raw, dtype=np.float64)
            except (TypeError, ValueError):
                raise InputError(f"CellCodes.{name} must be an array of numbers") from None
            if value.ndim != 2 or value.shape != shape:
                raise InputError(f"CellCodes.{name} must be of shape {shape}, got {value.shape}")
            given = value[~np.isnan(value)] if name in _OPTIONAL else value
            if not np.all(np.isfinite(given)):
                raise InputError(f"CellCodes.{name} must be finite")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if self.vegetation.size and (self.vegetation.min() < 0 or self.vegetation.max() > 1):
            raise InputError(
                f"CellCodes.vegetation must lie in [0, 1], got "
                f"[{self.vegetation.min():g}, {self.vegetation.max():g}]"
            )
        if not np.all((self.rubble == 0) | (self.rubble == 1)):
            raise InputError("CellCodes.rubble must be 0 or 1")
        for name in _OPTIONAL:
            value = getattr(self, name)
            if np.any(value <= 0):  # NaN compares False
                raise InputError(
                    f"CellCodes.{name} must be > 0 m where given, got {np.nanmin(value):g}"
                )

    @property
    def shape(self) -> tuple[int, int]:
        """(R, C), the number of cell rows and columns."""
        return self.vegetation.shape


def codes_from_annotations(annotations) -> CellCodes:
    """The codes of :class:`learch.terrain.annotate.Annotations` (no rock size, no plant height)."""
    return CellCodes(vegetation=annotations.vegetation, rubble=annotations.rubble)


def _check_shape(found: tuple[int, ...], want: tuple[int, int], where: str) -> None:
    if tuple(found) != tuple(want):
        raise InputError(
            f"{where}: a grid of {found[0]} x {found[1]} cells (rows x cols); the world's cell "
            f"grid is {want[0]} x {want[1]}"
            if len(found) == 2
            else f"{where}: expected a 2-D grid of {want[0]} x {want[1]} cells, got shape {found}"
        )


def read_codes_npz(
    path: str | os.PathLike,
    shape: tuple[int, int],
    cell_size: float | None = None,
    origin: tuple[float, float] | None = None,
) -> CellCodes:
    """Read the codes of an ``.npz`` on a grid of ``shape`` ``(R, C)`` cells.

    An annotations file (format ``roughnav.annotations``) must record ``cell_size`` and
    ``origin`` when they are given; a plain ``.npz`` holds ``vegetation`` and ``rubble`` (and
    optionally ``rock_size`` and ``plant_height``, NaN where not given) as ``(R, C)`` arrays,
    row 0 south.

    Raises
    ------
    InputError
        A missing field, another grid shape or cell size, or codes out of range.
    """
    from learch.terrain.annotate import ANNOTATIONS_FORMAT, load_annotations

    arrays, meta = load_npz(path)
    if meta.get("format") == ANNOTATIONS_FORMAT:
        ann = load_annotations(path)
        if cell_size is not None and abs(ann.cell_size - cell_size) > 1e-9 * cell_size:
            raise InputError(
                f"{path}: annotations of {ann.cell_size:g} m cells; the world is cut into "
                f"{cell_size:g} m cells"
            )
        if origin is not None and not np.allclose(ann.origin, origin, rtol=0, atol=1e-6):
            raise InputError(
                f"{path}: annotations of a grid with its south-west corner at {ann.origin}; the "
                f"world's is at {tuple(origin)}"
            )
        _check_shape(ann.shape, shape, str(path))
        return codes_from_annotations(ann)
    for name in LAYER_CODES:
        if name not in arrays:
            raise FormatError(f"{path}: field {name}: missing")
    fields = {name: arrays[name] for name in (*LAYER_CODES, *_OPTIONAL) if name in arrays}
    for name, value in fields.items():
        _check_shape(value.shape, shape, f"{path}: field {name}")
    try:
        return CellCodes(**fields)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def _layer(path: Path, code: str, shape: tuple[int, int]) -> np.ndarray:
    """One painted layer as ``(R, C)`` cell means of its 8-bit grey values, row 0 south."""
    from learch.world.images import check_header, decode

    header = check_header(path)
    rows, cols = shape
    n = header.height // rows if rows else 0
    if n < 1 or header.height != n * rows or header.width != n * cols:
        raise InputError(
            f"{path}: the {code} layer is {header.width} x {header.height} pixels; the cell grid "
            f"is {cols} x {rows} cells (width x height), so a layer must be {cols} x {rows} "
            "pixels or a whole multiple of it"
        )
    image = decode(path)
    if image.ndim == 3:
        colour = image[..., :3]
        if image.shape[2] < 3 or np.any(colour != colour[..., :1]):
            raise InputError(
                f"{path}: the {code} layer has {image.shape[2]} channels of different values; "
                "paint it in 8-bit grey"
            )
        image = image[..., 0]
    if image.dtype != np.uint8 or image.shape != (header.height, header.width):
        raise InputError(f"{path}: the {code} layer must be 8-bit grey, got {image.dtype} pixels")
    grey = image[::-1].astype(np.float64)  # painted north-up: row 0 is the northern edge
    return grey.reshape(rows, n, cols, n).mean(axis=(1, 3))


def read_layers(layers: Mapping[str, str | os.PathLike], shape: tuple[int, int]) -> CellCodes:
    """Read painted layers, one file per code, onto a grid of ``shape`` ``(R, C)`` cells.

    Parameters
    ----------
    layers : mapping of str to path
        Code (one of :data:`LAYER_CODES`) to its lossless 8-bit grey PNG or TIFF, north-up.
    shape : (int, int)
        The cell grid (rows, cols); each layer is ``(n R, n C)`` pixels, ``n >= 1`` whole.

    Returns
    -------
    CellCodes
        ``vegetation = mean / 255``, ``rubble = mean >= 128``; a code not given is 0.
    """
    unknown = [code for code in layers if code not in LAYER_CODES]
    if unknown:
        raise InputError(
            f"layer code {unknown[0]!r} is not one of {', '.join(LAYER_CODES)} (CODE=FILE)"
        )
    if not layers:
        raise InputError(f"no layer given; give one or more of {', '.join(LAYER_CODES)}")
    means = {}
    for code, path in layers.items():
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: file does not exist (the {code} layer)")
        means[code] = _layer(path, code, shape)
    zero = np.zeros(shape)
    vegetation = means.get("vegetation", zero) / 255.0
    rubble = (means["rubble"] >= RUBBLE_GREY).astype(np.float64) if "rubble" in means else zero
    return CellCodes(vegetation=vegetation, rubble=rubble)


def polygon_mask(
    rings: list[np.ndarray],
    shape: tuple[int, int],
    cell_size: float,
    origin: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """The cells whose centre lies inside a polygon (even-odd rule over all its rings).

    A scanline count: for each ring edge and each row of cell centres it spans (half-open in
    y, so a vertex on a row is counted once), the crossing's x is found and every cell centre
    strictly west of it toggles. A centre on the polygon's western or southern boundary is
    inside, on its eastern or northern one outside (as :func:`learch.grid.xy_to_cells` gives a
    point on a shared edge to the cell north or east of it).

    Parameters
    ----------
    rings : list of (K, 2) float64
        The polygon's rings in world metres (outer ring and holes, closed or not).
    shape : (int, int)
        The cell grid (R, C).
    cell_size : float
        Cell edge, m.
    origin : (float, float)
        South-west corner of the grid, m.

    Returns
    -------
    (R, C) bool

    Examples
    --------
    >>> square = np.array([[1.0, 1.0], [7.0, 1.0], [7.0, 5.0], [1.0, 5.0], [1.0, 1.0]])
    >>> polygon_mask([square], (3, 4), 2.0).astype(int).tolist()
    [[1, 1, 1, 0], [1, 1, 1, 0], [0, 0, 0, 0]]
    """
    rows, cols = shape
    px = origin[0] + (np.arange(cols) + 0.5) * cell_size
    py = origin[1] + (np.arange(rows) + 0.5) * cell_size
    hist = np.zeros(rows * (cols + 1), dtype=np.int64)
    for ring in rings:
        a, b = ring, np.roll(ring, -1, axis=0)
        lo = np.searchsorted(py, np.minimum(a[:, 1], b[:, 1]), side="left")
        hi = np.searchsorted(py, np.maximum(a[:, 1], b[:, 1]), side="left")
        span = hi - lo
        edge = np.repeat(np.arange(len(a)), span)
        if not edge.size:
            continue
        row = lo[edge] + np.arange(edge.size) - np.repeat(np.cumsum(span) - span, span)
        x1, y1, x2, y2 = a[edge, 0], a[edge, 1], b[edge, 0], b[edge, 1]
        xi = x1 + (py[row] - y1) * (x2 - x1) / (y2 - y1)
        west = np.searchsorted(px, xi, side="left")  # cells with px < xi
        hist += np.bincount(row * (cols + 1) + west, minlength=hist.size)
    hist = hist.reshape(rows, cols + 1)
    # crossings east of cell c: the edges whose count of western cells exceeds c
    east = np.cumsum(hist[:, :0:-1], axis=1)[:, ::-1]
    return east % 2 == 1


def _rings(coords: object, where: str) -> list[np.ndarray]:
    """A Polygon's coordinates checked: rings of >= 4 finite points, each closed."""
    if not isinstance(coords, list) or not coords:
        raise InputError(f"{where}: coordinates must be a non-empty list of rings")
    rings = []
    for i, ring in enumerate(coords):
        try:
            xy = np.array(ring, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(f"{where}: ring {i} must be a list of [x, y] points") from None
        if xy.ndim != 2 or xy.shape[1] < 2 or len(xy) < 4:
            raise InputError(f"{where}: ring {i} must hold at least 4 [x, y] points")
        xy = xy[:, :2]
        if not np.all(np.isfinite(xy)):
            raise InputError(f"{where}: ring {i} holds a non-finite coordinate")
        if not np.array_equal(xy[0], xy[-1]):
            raise InputError(
                f"{where}: ring {i} does not close (first point {xy[0].tolist()} != last point "
                f"{xy[-1].tolist()})"
            )
        rings.append(xy[:-1])
    return rings


def _property(props: dict, name: str, where: str) -> float | None:
    if name not in props or props[name] is None:
        return None
    value = props[name]
    if name == "rubble":
        if isinstance(value, int | float) and value in (0, 1):
            return float(value)
        raise InputError(f"{where}: property rubble must be true, false, 0 or 1, got {value!r}")
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{where}: property {name} must be a finite number, got {value!r}")
    if name == "vegetation" and not 0.0 <= value <= 1.0:
        raise InputError(f"{where}: property vegetation must lie in [0, 1], got {value!r}")
    if name in _OPTIONAL and value <= 0:
        raise InputError(f"{where}: property {name} must be > 0 m, got {value!r}")
    return float(value)


def read_geojson(
    path: str | os.PathLike,
    shape: tuple[int, int],
    cell_size: float,
    origin: tuple[float, float] = (0.0, 0.0),
) -> CellCodes:
    """Rasterise GeoJSON polygon annotations onto a grid of ``shape`` cells (see the module doc).

    Raises
    ------
    InputError
        Naming the file and the feature index: not a FeatureCollection, a geometry that is not
        a (Multi)Polygon, a ring that does not close, a property out of range.
    """
    doc = read_json(path)
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise FormatError(f"{path}: not a GeoJSON FeatureCollection")
    features = doc.get("features")
    if not isinstance(features, list):
        raise FormatError(f"{path}: field features: must be a list")
    grids = {
        "vegetation": np.zeros(shape),
        "rubble": np.zeros(shape),
        **{name: np.full(shape, np.nan) for name in _OPTIONAL},
    }
    for index, feature in enumerate(features):
        where = f"{path}: feature {index}"
        geometry = feature.get("geometry") if isinstance(feature, dict) else None
        if not isinstance(geometry, dict) or geometry.get("type") not in (
            "Polygon",
            "MultiPolygon",
        ):
            kind = geometry.get("type") if isinstance(geometry, dict) else type(geometry).__name__
            raise InputError(f"{where}: geometry must be a Polygon or MultiPolygon, got {kind!r}")
        props = feature.get("properties") or {}
        if not isinstance(props, dict):
            raise InputError(f"{where}: properties must be an object")
        values = {name: _property(props, name, where) for name in grids}
        coords = geometry.get("coordinates")
        if geometry["type"] == "Polygon":
            polygons = [coords]
        elif isinstance(coords, list) and coords:
            polygons = coords
        else:
            raise InputError(f"{where}: coordinates must be a non-empty list of polygons")
        mask = np.zeros(shape, dtype=bool)
        for part, polygon in enumerate(polygons):
            label = where if geometry["type"] == "Polygon" else f"{where}: polygon {part}"
            mask |= polygon_mask(_rings(polygon, label), shape, cell_size, origin)
        for name, value in values.items():
            if value is not None:
                grids[name][mask] = value
    return CellCodes(**grids)


def load_codes(
    world: World,
    cell_size: float,
    *,
    annotations: str | os.PathLike | None = None,
    layers: Mapping[str, str | os.PathLike] | None = None,
) -> CellCodes:
    """The codes of one source on ``world``'s grid of ``cell_size`` cells.

    ``annotations`` is an ``.npz`` (:func:`read_codes_npz`) or a ``.geojson``/``.json``
    (:func:`read_geojson`); ``layers`` maps codes to painted images (:func:`read_layers`).
    Exactly one of the two is given.
    """
    if (annotations is None) == (not layers):
        raise InputError("give the annotations either as one file or as painted layers, not both")
    _, rows, cols = cell_grid(world, cell_size)
    if layers:
        return read_layers(layers, (rows, cols))
    path = Path(annotations)
    if not path.is_file():
        raise InputError(f"{path}: file does not exist")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return read_codes_npz(path, (rows, cols), cell_size, world.origin)
    if suffix in (".geojson", ".json"):
        return read_geojson(path, (rows, cols), cell_size, world.origin)
    raise InputError(
        f"{path}: annotations must be an .npz grid or .geojson polygons, got {suffix or 'no'} "
        "suffix (painted layers come as --layer CODE=FILE)"
    )
