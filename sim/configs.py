"""The settings of a rollout: how the robot drives (:class:`DriveConfig`) and how the local
planner refines a path first (:class:`LocalConfig`).

They import no MuJoCo, so the CLI generates ``roughnav simulate``'s options from them without
loading the physics.

>>> DriveConfig().limit_for(10.0)
60.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from learch.errors import InputError
from learch.terrain.vegetation import VegetationDrag
from sim.control import PursuitConfig

__all__ = ["DriveConfig", "LocalConfig"]


@dataclass(frozen=True)
class LocalConfig:
    """Parameters of the local refinement. Lengths in metres, angles in rad, costs per metre.

    The defaults fit the robot of ``assets/husky.xml``: 0.67 m wide with its wheels, 0.13 m of
    ground clearance, tipping over statically at about 45 deg.
    """

    corridor: float = 3.0
    """Half-width of the corridor around the global path that the refined path keeps to,
    metres; about three quarters of a 4 m global cell either side."""
    step_height: float = 0.13
    """Rocks up to this tall are driven over (the chassis' ground clearance), metres."""
    half_width: float = 0.335
    """Half the robot's width, wheels included, metres: a rock's footprint is inflated by it."""
    buffer: float = 0.6
    """Width of the soft margin beyond an inflated rock, metres."""
    max_slope: float = math.radians(30.0)
    """Ground steeper than this is an obstacle, rad."""
    obstacle_cost: float = 1000.0
    """Cost of an inflated rock footprint or a too steep sample (finite: crossed if unavoidable)."""
    buffer_cost: float = 20.0
    """Cost at the inner edge of the soft margin, falling linearly to 0 at its outer edge."""
    vegetation_scale: float = 100.0
    """Vegetation resistance that adds a cost of 1, newtons."""
    vegetation_limit: float = 700.0
    """Vegetation resistance from which the robot stalls, costed as an obstacle, newtons (it
    pushes about 390 N; 600 N of resistance slows it 3.5x, 700 N stops it)."""
    deviation_cost: float = 1.0
    """Cost added at the corridor's edge; ``deviation_cost * (d / corridor)^2`` at distance ``d``
    from the global path."""
    trigger: float = 0.5
    """A path whose samples all have a hazard cost (cost - 1) at most this is left unchanged."""
    edge_margin: float = 0.5
    """Samples closer than this to the edge of the terrain are impassable, metres; keep it at
    least :attr:`DriveConfig.map_margin`."""
    vegetation: VegetationDrag | None = None
    """The vegetation force law whose resistance field is costed; None for the default."""

    def __post_init__(self) -> None:
        for name in (
            "corridor",
            "step_height",
            "max_slope",
            "obstacle_cost",
            "vegetation_scale",
            "vegetation_limit",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"LocalConfig.{name} must be a finite number > 0, got {value!r}")
        for name in ("half_width", "buffer", "buffer_cost", "deviation_cost", "trigger"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise InputError(f"LocalConfig.{name} must be a finite number >= 0, got {value!r}")
        if not self.max_slope < math.pi / 2:
            raise InputError(f"LocalConfig.max_slope must be < pi/2 rad, got {self.max_slope}")
        if not (math.isfinite(self.edge_margin) and self.edge_margin >= 0):
            raise InputError(f"LocalConfig.edge_margin must be >= 0 m, got {self.edge_margin!r}")
        if self.vegetation is not None and not isinstance(self.vegetation, VegetationDrag):
            raise InputError(
                f"LocalConfig.vegetation must be a VegetationDrag or None, got {self.vegetation!r}"
            )


@dataclass(frozen=True)
class DriveConfig:
    """Thresholds and rates of a rollout. Times in seconds, lengths in metres, angles in rad."""

    control: PursuitConfig = field(default_factory=PursuitConfig)
    """The path follower."""
    vegetation: VegetationDrag = field(default_factory=VegetationDrag)
    """The vegetation force law."""
    goal_tolerance: float = 1.0
    """``reached`` once the robot's centre is this close to the goal, metres."""
    stuck_time: float = 10.0
    """Window over which progress is judged, seconds."""
    stuck_progress: float = 1.0
    """``stuck`` if the progress along the path grew less than this in ``stuck_time``, metres."""
    tilt_limit: float = math.radians(60.0)
    """``flipped`` beyond this angle between the chassis' up axis and vertical, rad. The robot
    tips over statically at about 45-48 deg; 60 deg leaves no doubt."""
    time_limit: float | None = None
    """``timeout`` after this long, seconds; None for 30 s plus three times the path's length
    at cruise speed."""
    map_margin: float = 0.5
    """``left_map`` within this distance of the height field's edge, metres."""
    settle_time: float = 0.5
    """Time given to the robot to settle on its wheels before the clock starts, seconds."""
    control_period: float = 0.02
    """Period of the controller and of the verdict checks, seconds."""
    record_period: float = 0.1
    """Period of the trace samples, seconds."""
    loose_rocks: float = 0.0
    """Fraction of rocks that are loose when :func:`drive` builds the scene itself."""
    local: LocalConfig | None = field(default_factory=LocalConfig)
    """The local planner that refines the path around small obstacles before it is smoothed
    (:func:`sim.local.refine_path`); None drives the path as given."""

    def __post_init__(self) -> None:
        if self.local is not None and not isinstance(self.local, LocalConfig):
            raise InputError(f"DriveConfig.local must be a LocalConfig or None, got {self.local!r}")
        if not isinstance(self.control, PursuitConfig):
            raise InputError(f"DriveConfig.control must be a PursuitConfig, got {self.control!r}")
        if not isinstance(self.vegetation, VegetationDrag):
            raise InputError(
                f"DriveConfig.vegetation must be a VegetationDrag, got {self.vegetation!r}"
            )
        for name in (
            "goal_tolerance",
            "stuck_time",
            "stuck_progress",
            "tilt_limit",
            "control_period",
            "record_period",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"DriveConfig.{name} must be a finite number > 0, got {value!r}")
        for name in ("map_margin", "settle_time"):
            if not getattr(self, name) >= 0:
                raise InputError(f"DriveConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.time_limit is not None and not self.time_limit > 0:
            raise InputError(f"DriveConfig.time_limit must be > 0 s or None, got {self.time_limit}")
        if not 0.0 <= self.loose_rocks <= 1.0:
            raise InputError(f"DriveConfig.loose_rocks must lie in [0, 1], got {self.loose_rocks}")

    def limit_for(self, length: float) -> float:
        """The time limit (s) of a path of ``length`` metres."""
        if self.time_limit is not None:
            return float(self.time_limit)
        return 30.0 + 3.0 * length / self.control.cruise_speed
