"""Realising an annotated map: rocks, plants and grass placed on a bare world to match its codes.

An imported DEM comes bare; a person's annotated map (:class:`learch.terrain.annotation_io.
CellCodes`: vegetation density, rubble yes/no, optionally rock size and plant height, per cell)
says what stands on it. :func:`realize` places rocks and plants, seeded, so that annotating the
result (:func:`learch.terrain.annotate.annotate` at the same cell size) gives the codes back:

- **rubble exactly.** A rubble cell gets rocks of base diameter ``rock_size`` (the cell's, else
  :attr:`RealizeConfig.rock_size`) and height ``rock_aspect * rock_size``, as many as cover
  about :attr:`RealizeConfig.rock_cover` of the cell, each drawn uniformly among the positions
  whose footprint lies wholly inside the cell. The cover is then measured on the world's samples
  (:func:`learch.terrain.cells.surface_layers`, the rasterisation the annotator uses), and a
  cell that codes neither by cover (:data:`~learch.terrain.annotate.RUBBLE_MIN_COVER`) nor by
  height (:data:`~learch.terrain.annotate.RUBBLE_MIN_HEIGHT`) gets as many rocks again, up to
  :attr:`RealizeConfig.max_rounds` times. A cell without rubble gets no rock, and no rock
  reaches out of its cell, so no neighbour flips;
- **vegetation to rounding.** A vegetated cell with a ``plant_height`` gets one plant of that
  height inside it, its canopy radius ``0.45 height^0.6`` (as the generator's) clipped to
  [0.3, 2.5] m and to 0.45 of the cell, its density chosen so that the canopy carries
  :attr:`RealizeConfig.plant_share` of the cell's density. Grass, uniform over the cell's
  samples, carries the rest: the annotator's mean density of independent layers,
  ``mean(1 - (1 - g)(1 - p_s))``, equals the code ``v`` for ``g = 1 - (1 - v) / mean(1 - p_s)``
  over the canopy densities ``p_s`` of the cell's samples, measured on the same rasterisation;
- **slope unchanged:** the elevation is kept as it is.

Whatever rocks, plants and grass the bare world held are replaced; its elevation, resolution,
origin, ``world_id`` and ``crs`` are kept. The same world, codes and seed give the same world.
A code that cannot be realised (a rock larger than its cell, a grid of another shape) is refused
before anything is placed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from learch.checks import check_seed
from learch.errors import InputError
from learch.terrain.annotate import RUBBLE_MIN_COVER, RUBBLE_MIN_HEIGHT
from learch.terrain.annotation_io import CellCodes
from learch.terrain.cells import blocks, cell_grid, surface_layers
from learch.world.world import World

__all__ = ["RealizeConfig", "realize"]

MAX_ROCKS_PER_CELL = 1024
"""The most rocks one cell may get, all rounds together."""
CANOPY_MIN, CANOPY_MAX = 0.3, 2.5
"""Bounds of a realised plant's canopy radius, m (before the cell's own bound)."""
CANOPY_CELL_SHARE = 0.45
"""The largest canopy radius as a fraction of the cell edge (the canopy stays in its cell)."""


@dataclass(frozen=True)
class RealizeConfig:
    """How codes become rocks and plants; the defaults run."""

    rock_size: float = 0.8
    """Base diameter of a rubble cell's rocks where its codes give none, m."""
    rock_aspect: float = 0.5
    """Rock height over base diameter (0.5: as tall as its base radius)."""
    rock_cover: float = 0.1
    """Fraction of a rubble cell the rocks aim to cover (at least the coding's minimum)."""
    plant_share: float = 0.5
    """Share of a vegetated cell's density its plant's canopy carries, where it has a plant."""
    max_rounds: int = 8
    """Top-up rounds for a rubble cell whose rocks do not yet code as rubble."""

    def __post_init__(self) -> None:
        for name, low, high in (
            ("rock_size", 0.0, math.inf),
            ("rock_aspect", 0.0, 10.0),
            ("rock_cover", 0.0, 1.0),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and low < value <= high
            ):
                raise InputError(
                    f"RealizeConfig.{name} must lie in ({low:g}, {high:g}], got {value!r}"
                )
        share = self.plant_share
        if isinstance(share, bool) or not (isinstance(share, int | float) and 0 <= share <= 1):
            raise InputError(f"RealizeConfig.plant_share must lie in [0, 1], got {share!r}")
        rounds = self.max_rounds
        if isinstance(rounds, bool) or not isinstance(rounds, int) or not 0 <= rounds <= 64:
            raise InputError(
                f"RealizeConfig.max_rounds must be an integer in [0, 64], got {rounds!r}"
            )


def _inside_cells(
    rng: np.random.Generator,
    cells: np.ndarray,
    radius: np.ndarray,
    cell_size: float,
    origin: tuple[float, float],
) -> np.ndarray:
    """Uniform ``(N, 2)`` centres of discs of ``radius`` lying wholly in their ``(N, 2)`` cells."""
    free = cell_size - 2.0 * radius
    corner = np.column_stack(
        [origin[0] + cells[:, 1] * cell_size, origin[1] + cells[:, 0] * cell_size]
    )
    return corner + radius[:, None] + rng.random((len(cells), 2)) * free[:, None]


def realize(
    world: World,
    codes: CellCodes,
    cell_size: float = 4.0,
    seed: int = 0,
    config: RealizeConfig | None = None,
) -> World:
    """Place rocks, plants and grass on ``world`` so that it codes as ``codes``.

    Parameters
    ----------
    world : World
        The ground (its rocks, plants and grass are replaced).
    codes : CellCodes
        ``(R, C)`` codes on the world's grid of ``cell_size`` cells.
    cell_size : float
        Cell edge, m: a whole multiple of the resolution that divides the map.
    seed : int
        Seed of the rocks' and plants' positions and of the rock meshes.
    config : RealizeConfig, optional

    Returns
    -------
    World

    Raises
    ------
    InputError
        A grid of another shape, a rock larger than its cell, or a rubble cell that still does
        not code as rubble after every top-up round.

    Examples
    --------
    >>> from learch.terrain.annotate import annotate
    >>> bare = World(elevation=np.zeros((16, 16)), resolution=0.5)
    >>> codes = CellCodes(vegetation=np.array([[0.0, 0.3], [0.8, 0.0]]),
    ...                   rubble=np.array([[1.0, 0.0], [0.0, 0.0]]))
    >>> a = annotate(realize(bare, codes, cell_size=4.0, seed=1), cell_size=4.0)
    >>> a.rubble.tolist(), np.round(a.vegetation, 9).tolist()
    ([[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.3], [0.8, 0.0]])
    """
    cfg = RealizeConfig() if config is None else config
    seed = check_seed(seed)
    k, rows, cols = cell_grid(world, cell_size)
    if codes.shape != (rows, cols):
        raise InputError(
            f"annotations of {codes.shape[0]} x {codes.shape[1]} cells (rows x cols); the world's "
            f"grid of {cell_size:g} m cells is {rows} x {cols}"
        )
    h, res = float(cell_size), world.resolution
    rubble = np.argwhere(codes.rubble > 0)
    size = codes.rock_size[rubble[:, 0], rubble[:, 1]]
    size = np.where(np.isnan(size), cfg.rock_size, size)
    if size.size and size.max() > h * (1 + 1e-12):
        i = int(np.argmax(size))
        raise InputError(
            f"rock_size {size[i]:g} m in cell (row {rubble[i, 0]}, col {rubble[i, 1]}) is larger "
            f"than the {h:g} m cell; a cell's rocks must fit inside it"
        )
    radius = np.minimum(size / 2.0, h / 2.0)
    footprint = np.maximum(np.pi * radius**2, res * res)
    count = np.clip(np.ceil(cfg.rock_cover * h * h / footprint), 1, MAX_ROCKS_PER_CELL)
    count = count.astype(np.int64)

    vegetated = (codes.vegetation > 0) & ~np.isnan(codes.plant_height)
    plant_cells = np.argwhere(vegetated)
    plant_height = codes.plant_height[vegetated]
    canopy = np.clip(0.45 * plant_height**0.6, CANOPY_MIN, CANOPY_MAX)
    canopy = np.minimum(canopy, CANOPY_CELL_SHARE * h)

    rng = np.random.default_rng(seed)
    plant_xy = _inside_cells(rng, plant_cells, canopy, h, world.origin)
    parts: list[tuple[np.ndarray, np.ndarray]] = []  # (rock -> rubble cell index, centres)
    todo = np.arange(len(rubble))
    total = np.zeros(len(rubble), dtype=np.int64)
    for _ in range(cfg.max_rounds + 1):
        owner = np.repeat(todo, count[todo])
        parts.append((owner, _inside_cells(rng, rubble[owner], radius[owner], h, world.origin)))
        total[todo] += count[todo]
        owner = np.concatenate([p[0] for p in parts])
        trial = world.replace(
            rock_xy=np.concatenate([p[1] for p in parts]),
            rock_radius=radius[owner],
            rock_height=cfg.rock_aspect * size[owner],
            rock_seed=np.zeros(len(owner), dtype=np.int64),
            plant_xy=plant_xy,
            plant_radius=canopy,
            plant_height=plant_height,
            plant_density=np.ones(len(canopy)),
            grass=None,
        )
        layers = surface_layers(trial)
        rock_h = blocks(layers.rock_height, k)[rubble[:, 0], rubble[:, 1]]
        coded = (np.mean(rock_h > 0, axis=-1) >= RUBBLE_MIN_COVER) | (
            rock_h.max(axis=-1, initial=0.0) >= RUBBLE_MIN_HEIGHT
        )
        todo = np.flatnonzero(~coded & (total + count <= MAX_ROCKS_PER_CELL))
        if coded.all() or not todo.size:
            break
    if not coded.all():
        i = int(np.flatnonzero(~coded)[0])
        raise InputError(
            f"cannot realise rubble in cell (row {rubble[i, 0]}, col {rubble[i, 1]}): "
            f"{total[i]} rocks of {size[i]:g} m do not cover {RUBBLE_MIN_COVER:.0%} of it"
        )

    # Canopies at density 1 claimed their samples (density 1 - 1e-12 after the clamp).
    claimed = blocks(layers.veg_density, k).mean(axis=-1) / (1.0 - 1e-12)
    f = claimed[vegetated]
    v = codes.vegetation[vegetated]
    density = np.minimum(cfg.plant_share * v / np.maximum(f, 1e-300), 1.0)
    clear = np.ones((rows, cols))  # mean over each cell of (1 - canopy density)
    clear[vegetated] = 1.0 - f * np.minimum(density, 1.0 - 1e-12)
    grass = np.clip(1.0 - (1.0 - codes.vegetation) / clear, 0.0, 1.0)
    keep = density > 0
    return world.replace(
        rock_xy=trial.rock_xy,
        rock_radius=trial.rock_radius,
        rock_height=trial.rock_height,
        rock_seed=rng.integers(0, 2**31 - 1, len(owner)),
        plant_xy=plant_xy[keep],
        plant_radius=canopy[keep],
        plant_height=plant_height[keep],
        plant_density=density[keep],
        grass=np.repeat(np.repeat(grass, k, axis=0), k, axis=1),
    )
