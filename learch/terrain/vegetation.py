"""The vegetation proxy: plants and grass resist the robot through a force law, not contacts.

Stems in MuJoCo either block a robot (soft contacts) or cost about 5x in speed (jointed stems),
so plants are visual only for contact, and their effect is a resistance field
(:func:`vegetation_resistance`) turned into a drag force on the chassis by
:class:`VegetationDrag`, which :func:`sim.rollout.drive` applies through ``xfrc_applied``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from learch.errors import InputError
from learch.grid import disc_window
from learch.world.world import World

__all__ = ["VegetationDrag", "traction_limit", "vegetation_resistance"]


@dataclass(frozen=True)
class VegetationDrag:
    """The vegetation proxy: a resistance field and the force law it exerts on the robot.

    Every plant adds, over its canopy disc, ``density * force_per_m * min(height, height_cap)``
    newtons of resistance ``R``; grass adds ``grass * grass_force``. The field is averaged over
    the robot's footprint and capped at ``max_force``. Moving at speed ``v`` through resistance
    ``R`` costs a force opposed to the motion of

        ``R * ((1 - a) * min(v / speed_scale, 1) + a * v / reference_speed)``,

    with ``a = viscous_fraction``: a stem-bending part that holds even at a crawl (regularised
    Coulomb friction) and a part that grows with speed. The robot's wheels push at most about
    360 N, so with the defaults dense vegetation a metre or more tall (``R`` of 1000 N and more)
    stops it, a shrub of density 0.5 and 1 m tall (500 N) halves its speed, and sparse grass
    (tens of newtons) barely slows it.
    """

    force_per_m: float = 1000.0
    """Resistance of fully dense vegetation per metre of plant height, N/m."""
    height_cap: float = 1.2
    """Plant height above which the robot meets no more foliage, metres."""
    grass_force: float = 40.0
    """Resistance of grass of density 1, N."""
    viscous_fraction: float = 0.5
    """Share ``a`` of the resistance that grows linearly with speed, in [0, 1]."""
    speed_scale: float = 0.1
    """Speed below which the static part fades out linearly, m/s."""
    reference_speed: float = 1.0
    """Speed at which the resistance equals ``R``, m/s."""
    footprint: float = 0.8
    """Diameter of the square the field is averaged over (about the robot's width), metres."""
    max_force: float = 3000.0
    """Cap of ``R``, N: far beyond what the robot can push, and low enough for the force to be
    integrated stably at the physics timestep."""

    def __post_init__(self) -> None:
        for name in ("force_per_m", "height_cap", "grass_force"):
            if not getattr(self, name) >= 0:
                raise InputError(f"VegetationDrag.{name} must be >= 0, got {getattr(self, name)}")
        if not 0 <= self.viscous_fraction <= 1:
            raise InputError(
                f"VegetationDrag.viscous_fraction must lie in [0, 1], got {self.viscous_fraction}"
            )
        for name in ("speed_scale", "reference_speed", "footprint", "max_force"):
            if not getattr(self, name) > 0:
                raise InputError(f"VegetationDrag.{name} must be > 0, got {getattr(self, name)}")

    def force(self, resistance: float, speed: float) -> float:
        """Magnitude (N) of the drag at ``speed`` (m/s, >= 0) through ``resistance`` (N).

        Examples
        --------
        >>> drag = VegetationDrag()
        >>> round(drag.force(100.0, 1.0), 9), round(drag.force(100.0, 0.05), 9)
        (100.0, 27.5)
        """
        a = self.viscous_fraction
        return resistance * (
            (1.0 - a) * min(speed / self.speed_scale, 1.0) + a * speed / self.reference_speed
        )

    def speed_at(self, resistance: np.ndarray, push: np.ndarray) -> np.ndarray:
        """The steady speed (m/s) at which the drag through ``resistance`` (N) equals ``push``
        (N): the inverse of :meth:`force` in speed (unbounded above: no motor limit here).

        >>> drag = VegetationDrag()
        >>> drag.speed_at(np.array([100.0, 100.0]), np.array([100.0, 27.5])).round(9).tolist()
        [1.0, 0.05]
        """
        r = np.maximum(np.asarray(resistance, dtype=np.float64), 1e-9)
        push = np.asarray(push, dtype=np.float64)
        a = self.viscous_fraction
        knee = self.force(1.0, self.speed_scale)  # drag per newton of R at speed_scale
        slow = push / (r * ((1.0 - a) / self.speed_scale + a / self.reference_speed))
        if a == 0.0:  # pure Coulomb: past the knee nothing holds it back
            fast = np.full(np.broadcast(r, push).shape, np.inf)
        else:
            fast = self.reference_speed * (push / r - (1.0 - a)) / a
        return np.where(push >= knee * r, fast, slow)

    def stiffness(self, resistance: float) -> float:
        """Largest d(force)/d(speed) of the law at ``resistance`` (N), in N s/m."""
        a = self.viscous_fraction
        return resistance * ((1.0 - a) / self.speed_scale + a / self.reference_speed)


def vegetation_resistance(world: World, drag: VegetationDrag | None = None) -> np.ndarray:
    """The vegetation resistance field on the world's elevation grid.

    Returns
    -------
    (H, W) float64, newtons
        ``R`` of :class:`VegetationDrag` at each elevation sample, averaged over the robot's
        footprint.

    Examples
    --------
    >>> w = World(np.zeros((8, 8)), plant_xy=[[2.0, 2.0]], plant_radius=[1.0],
    ...           plant_height=[0.5], plant_density=[0.5])
    >>> r = vegetation_resistance(w, VegetationDrag(footprint=0.1))
    >>> float(r[3, 3]), float(r[0, 7])
    (250.0, 0.0)
    """
    drag = VegetationDrag() if drag is None else drag
    h = world.resolution
    field = world.grass * drag.grass_force
    strength = (
        world.plant_density * drag.force_per_m * np.minimum(world.plant_height, drag.height_cap)
    )
    for (px, py), radius, s in zip(world.plant_xy, world.plant_radius, strength, strict=True):
        window = disc_window((px, py), radius, h, world.origin, world.shape)
        if window is None:
            continue
        rows, cols, ys, xs = window
        inside = (xs[None, :] - px) ** 2 + (ys[:, None] - py) ** 2 <= radius**2
        field[rows, cols] += s * inside
    size = round(drag.footprint / h)
    if size > 1:
        field = ndimage.uniform_filter(field, size=size, mode="nearest")
    return np.minimum(field, drag.max_force)


def traction_limit(level: float, sigma: np.ndarray, angle: float) -> np.ndarray:
    """What the robot pushes through on a slope ``sigma`` (rad, in ``[0, angle]``), given
    ``level`` on level ground and the slope ``angle`` (rad) at which its wheels' traction is
    used up: ``level * sin(angle - sigma) / sin(angle)``.

    The wheels' Coulomb traction uphill, ``m g (mu cos sigma - sin sigma)`` with ``mu = tan
    angle``, is ``m g sin(angle - sigma) / cos(angle)``: it falls in that ratio from level
    ground. The calibrated truth and the local planner both scale their vegetation limits by it.

    >>> traction_limit(600.0, np.radians([0.0, 15.0, 30.0]), np.radians(30.0)).round(6).tolist()
    [600.0, 310.582854, 0.0]
    """
    return level * np.sin(angle - sigma) / math.sin(angle)
