"""The settings of a rollout: how the robot drives (:class:`DriveConfig`), how the physics is
simulated (:class:`PhysicsConfig`) and how the local planner refines a path first
(:class:`LocalConfig`); the simulated LiDAR's (:class:`LidarConfig`, used by :mod:`sim.lidar`);
and how a navigating robot senses and replans (:class:`NavConfig`, used by :mod:`sim.navigate`).

Two named drive configurations exist: :meth:`DriveConfig.reference`, the settings the robot
was built and calibrated with (every comparison of a faster setting is made against it), and
:meth:`DriveConfig.fast`, the cheaper settings measured to give the same verdicts
(``docs/simulation.md``, "Physics settings").

They import no MuJoCo, so the CLI generates ``roughnav simulate``'s and ``roughnav scan``'s
options from them without loading the physics.

>>> DriveConfig().limit_for(10.0)
60.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from learch.errors import InputError
from learch.terrain.vegetation import VegetationDrag
from sim.control import PursuitConfig

__all__ = [
    "WHEEL_CONTACTS",
    "DriveConfig",
    "LidarConfig",
    "LocalConfig",
    "NavConfig",
    "PhysicsConfig",
]

WHEEL_CONTACTS = ("cylinder", "sphere")
"""The shapes a wheel touches the height field with (:attr:`PhysicsConfig.wheel_contact`)."""


@dataclass(frozen=True)
class PhysicsConfig:
    """How MuJoCo simulates a scene: the settings :func:`sim.scene.build_scene` puts into it.

    The defaults are :meth:`fast`. :meth:`reference` is the robot's own MJCF
    (``assets/husky.xml``: 5 ms, ``implicitfast``, cylinder wheels) with MuJoCo's default
    solver settings and the sensors on; the fast settings differ in the wheels' contact with the
    terrain and the sensors, and were measured to give the reference's verdicts and limits
    (``docs/simulation.md``, "Physics settings").
    """

    timestep: float = 0.005
    """Physics step, seconds."""
    wheel_contact: str = "sphere"
    """Shape each wheel touches the height field with: ``cylinder`` (the wheel itself), or
    ``sphere`` (a sphere of the wheel's radius at its centre; rocks still meet the cylinder),
    a far cheaper collision against the terrain."""
    iterations: int = 100
    """Most iterations of MuJoCo's constraint solver per step."""
    tolerance: float = 1e-8
    """Tolerance at which the constraint solver stops early."""
    sensors: bool = False
    """Compute the robot's sensors (IMU, wheel speeds and torques). Rollouts read none of them;
    they matter only to a user who steps the scene and reads ``MjData.sensordata``."""

    def __post_init__(self) -> None:
        if not (
            isinstance(self.timestep, int | float)
            and math.isfinite(self.timestep)
            and 0 < self.timestep <= 0.05
        ):
            raise InputError(
                f"PhysicsConfig.timestep must lie in (0, 0.05] s, got {self.timestep!r}"
            )
        if self.wheel_contact not in WHEEL_CONTACTS:
            raise InputError(
                f"PhysicsConfig.wheel_contact must be one of {', '.join(WHEEL_CONTACTS)}, "
                f"got {self.wheel_contact!r}"
            )
        if isinstance(self.iterations, bool) or not (
            isinstance(self.iterations, int) and self.iterations >= 1
        ):
            raise InputError(
                f"PhysicsConfig.iterations must be an integer >= 1, got {self.iterations!r}"
            )
        if not (
            isinstance(self.tolerance, int | float)
            and math.isfinite(self.tolerance)
            and self.tolerance >= 0
        ):
            raise InputError(
                f"PhysicsConfig.tolerance must be a finite number >= 0, got {self.tolerance!r}"
            )
        if not isinstance(self.sensors, bool):
            raise InputError(f"PhysicsConfig.sensors must be True or False, got {self.sensors!r}")

    @classmethod
    def reference(cls) -> PhysicsConfig:
        """The settings the robot was built and calibrated with (see the class docstring)."""
        return cls(
            timestep=0.005, wheel_contact="cylinder", iterations=100, tolerance=1e-8, sensors=True
        )

    @classmethod
    def fast(cls) -> PhysicsConfig:
        """The cheaper settings: sphere contacts with the terrain, sensors off, same step."""
        return cls(
            timestep=0.005, wheel_contact="sphere", iterations=100, tolerance=1e-8, sensors=False
        )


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
    """Vegetation resistance from which the robot stalls on level ground, costed as an
    obstacle, newtons (it pushes about 390 N; 600 N of resistance slows it 3.5x, 700 N stops
    it)."""
    traction_angle: float | None = math.radians(35.0)
    """Slope at which the wheels' traction is used up, rad; None keeps the vegetation limit of
    level ground everywhere. The limit falls with the ground's slope ``σ`` as the traction left
    for pushing does, by ``sin(traction_angle - σ) / sin(traction_angle)``
    (:func:`learch.terrain.vegetation.traction_limit`, read as if every slope were
    climbed)."""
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
        angle = self.traction_angle
        number = isinstance(angle, int | float) and not isinstance(angle, bool)
        if angle is not None and not (number and 0 < angle < math.pi / 2):
            shown = f"{angle:g} rad ({math.degrees(angle):g} degrees)" if number else repr(angle)
            raise InputError(
                "LocalConfig.traction_angle must be an angle in (0, pi/2) rad (0 to 90 degrees) "
                f"or None, got {shown}"
            )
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
    control_period: float = 0.05
    """Period of the controller and of the verdict checks, seconds (a multiple of the
    physics step; the reference settings use 0.02)."""
    record_period: float = 0.1
    """Period of the trace samples, seconds."""
    loose_rocks: float = 0.0
    """Fraction of rocks that are loose when :func:`drive` builds the scene itself."""
    local: LocalConfig | None = field(default_factory=LocalConfig)
    """The local planner that refines the path around small obstacles before it is smoothed
    (:func:`sim.local.refine_path`); None drives the path as given."""
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    """How MuJoCo simulates the scene (:func:`sim.scene.build_scene`). The defaults of this
    class are :meth:`fast`'s; :meth:`reference` gives the settings the robot was built and
    calibrated with."""

    @classmethod
    def reference(cls, **changes) -> DriveConfig:
        """Today's reference settings: :meth:`PhysicsConfig.reference`, control at 50 Hz.

        ``changes`` set other fields (``DriveConfig.reference(local=None)``).

        >>> DriveConfig.reference().physics.wheel_contact, DriveConfig.reference().control_period
        ('cylinder', 0.02)
        """
        return cls(**{"physics": PhysicsConfig.reference(), "control_period": 0.02, **changes})

    @classmethod
    def fast(cls, **changes) -> DriveConfig:
        """The cheaper settings (the defaults): :meth:`PhysicsConfig.fast`, control at 20 Hz.

        ``changes`` set other fields, as for :meth:`reference`.

        >>> DriveConfig.fast() == DriveConfig()
        True
        """
        return cls(**{"physics": PhysicsConfig.fast(), "control_period": 0.05, **changes})

    def __post_init__(self) -> None:
        if self.local is not None and not isinstance(self.local, LocalConfig):
            raise InputError(f"DriveConfig.local must be a LocalConfig or None, got {self.local!r}")
        if not isinstance(self.control, PursuitConfig):
            raise InputError(f"DriveConfig.control must be a PursuitConfig, got {self.control!r}")
        if not isinstance(self.vegetation, VegetationDrag):
            raise InputError(
                f"DriveConfig.vegetation must be a VegetationDrag, got {self.vegetation!r}"
            )
        if not isinstance(self.physics, PhysicsConfig):
            raise InputError(f"DriveConfig.physics must be a PhysicsConfig, got {self.physics!r}")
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


@dataclass(frozen=True)
class LidarConfig:
    """A LiDAR and the way it is flown or carried; the defaults run."""

    density: float = 20.0
    """Survey: nominal returns per square metre on level ground at the mean height."""
    altitude: float = 60.0
    """Survey: flight height above the highest ground, metres."""
    half_scan_angle: float = math.radians(15.0)
    """Survey: half the fan's opening across track, rad."""
    mast_height: float = 1.0
    """Along a path: height of the sensor above the ground, metres."""
    channels: int = 16
    """Along a path: number of beams, evenly spread in elevation."""
    elevation_min: float = math.radians(-25.0)
    """Along a path: elevation of the lowest beam, rad (negative: below horizontal)."""
    elevation_max: float = math.radians(5.0)
    """Along a path: elevation of the highest beam, rad."""
    angular_resolution: float = math.radians(1.0)
    """Along a path: azimuth step of the sweep, rad."""
    station_spacing: float = 2.0
    """Along a path: distance between scan stations, metres."""
    max_range: float = 150.0
    """Farthest return, metres."""
    range_noise: float = 0.02
    """Standard deviation of the range error, metres."""
    dropout: float = 0.0
    """Probability that a return is lost, in [0, 1)."""
    seed: int = 0
    """Seed of the canopy, grass, noise and dropout draws."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InputError(f"LidarConfig.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise InputError(f"LidarConfig.{f.name} must be finite, got {value!r}")
        positive = ("density", "altitude", "mast_height", "angular_resolution")
        positive += ("station_spacing", "max_range")
        for name in positive:
            if getattr(self, name) <= 0:
                raise InputError(f"LidarConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if not 0 < self.half_scan_angle < math.radians(60):
            raise InputError(
                f"LidarConfig.half_scan_angle must lie in (0, 60) degrees, got "
                f"{math.degrees(self.half_scan_angle):g}"
            )
        if not (isinstance(self.channels, int) and self.channels >= 1):
            raise InputError(f"LidarConfig.channels must be an integer >= 1, got {self.channels!r}")
        if not -math.pi / 2 <= self.elevation_min <= self.elevation_max <= math.pi / 2:
            raise InputError(
                "LidarConfig needs -90 <= elevation_min <= elevation_max <= 90 degrees, got "
                f"{math.degrees(self.elevation_min):g} and {math.degrees(self.elevation_max):g}"
            )
        if self.range_noise < 0:
            raise InputError(f"LidarConfig.range_noise must be >= 0 m, got {self.range_noise!r}")
        if not 0 <= self.dropout < 1:
            raise InputError(f"LidarConfig.dropout must lie in [0, 1), got {self.dropout!r}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise InputError(f"LidarConfig.seed must be an integer >= 0, got {self.seed!r}")

    @property
    def swath(self) -> float:
        """Survey: width of ground one flight line covers, metres."""
        return 2.0 * self.altitude * math.tan(self.half_scan_angle)


FREE_SPACE = ("carve", "ignore")
"""Values of :attr:`NavConfig.free_space`."""


@dataclass(frozen=True)
class NavConfig:
    """How the robot senses and replans while it navigates. Times in s, lengths in m."""

    scan_period: float = 1.0
    """Time between two scans of the mast LiDAR, seconds (>= the control period)."""
    replan_period: float = 2.0
    """Time between two replannings, seconds (>= the control period)."""
    sensor_range: float = 30.0
    """Farthest return of the LiDAR, metres (> 0)."""
    unknown_cost: float = 1.0
    """Price of an unknown cell, as a multiple of the model's cost of a flat, empty cell."""
    lidar: LidarConfig = field(
        default_factory=lambda: LidarConfig(angular_resolution=math.radians(2.0))
    )
    """The LiDAR's other settings (its ``max_range`` is replaced by ``sensor_range``, its
    ``seed`` by :func:`navigate`'s)."""
    sensed: Any = None
    """How returns become annotations: a :class:`learch.terrain.sensed.SensedConfig`, or None
    for its defaults."""
    margin: int = 1
    """Cells of context around a window of re-annotated tiles (the ground filter reaches about
    one 4 m cell)."""
    tile: int = 4
    """Edge of the tiles by which cells are re-annotated, cells; due tiles that touch are
    coded together, in one window."""
    refresh: float = 2.0
    """A cell is coded again once its returns have grown this many times over."""
    perception: str = "sensed"
    """What a known cell's features are: ``"sensed"``, its sensed entities; ``"truth"``, the
    ground truth's annotation of it (a diagnosis: what sensing errors cost)."""
    commit_distance: float = 3.0
    """A new path keeps to the current one for this far ahead of the robot, metres, and is
    planned from there: the robot does not turn on the spot at a replanning (0: from where
    it stands)."""
    switch_margin: float = 0.05
    """The robot leaves its route for a new one only if that costs less than ``1 -
    switch_margin`` times the rest of its route on the same map (hysteresis against
    flip-flopping between near-equal routes)."""
    free_space: str = "carve"
    """What a ray that crossed a pixel without meeting anything says of the ground there:
    ``"carve"``, that it lies below the ray, so the far side of an edge the mast cannot see
    down reads as the drop it at least is (:func:`learch.terrain.sensed.carve`, for the robot
    slope coding); ``"ignore"``, nothing (the hole filling levels it)."""

    lethal_slope: float | None = 40.0
    """Sensed slope (degrees) above which a known cell is impassable whatever the learned cost
    says: the robot's own limit (the bundled calibration passes 35° at every heading) with a
    margin for the sensed slope's error (median about 4°); None: no such limit. Chosen on the
    demo's held-out pairs (``docs/navigation.md``)."""

    def __post_init__(self) -> None:
        if self.lethal_slope is not None and not (
            isinstance(self.lethal_slope, int | float)
            and not isinstance(self.lethal_slope, bool)
            and 0 < self.lethal_slope < 90
        ):
            raise InputError(
                f"NavConfig.lethal_slope must be None or degrees in (0, 90), got "
                f"{self.lethal_slope!r}"
            )
        for name in ("scan_period", "replan_period", "sensor_range", "unknown_cost"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise InputError(f"NavConfig.{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"NavConfig.{name} must be a finite number > 0, got {value!r}")
        if not isinstance(self.lidar, LidarConfig):
            raise InputError(f"NavConfig.lidar must be a LidarConfig, got {self.lidar!r}")
        if self.sensed is not None:
            from learch.terrain.sensed import SensedConfig

            if not isinstance(self.sensed, SensedConfig):
                raise InputError(
                    f"NavConfig.sensed must be a SensedConfig or None, got {self.sensed!r}"
                )
        for name, low in (("margin", 0), ("tile", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise InputError(f"NavConfig.{name} must be an integer >= {low}, got {value!r}")
        if self.free_space not in FREE_SPACE:
            raise InputError(
                f"NavConfig.free_space must be 'carve' or 'ignore', got {self.free_space!r}"
            )
        if self.perception not in ("sensed", "truth"):
            raise InputError(
                f"NavConfig.perception must be 'sensed' or 'truth', got {self.perception!r}"
            )
        if not (
            isinstance(self.commit_distance, int | float)
            and math.isfinite(self.commit_distance)
            and self.commit_distance >= 0
        ):
            raise InputError(
                f"NavConfig.commit_distance must be a finite number >= 0 m, got "
                f"{self.commit_distance!r}"
            )
        if not (isinstance(self.switch_margin, int | float) and 0 <= self.switch_margin < 1):
            raise InputError(
                f"NavConfig.switch_margin must lie in [0, 1), got {self.switch_margin!r}"
            )
        if not (isinstance(self.refresh, int | float) and self.refresh >= 1):
            raise InputError(f"NavConfig.refresh must be a number >= 1, got {self.refresh!r}")

    def check_rates(self, drive: DriveConfig) -> None:
        """Refuse a scan or replan period shorter than ``drive``'s control period."""
        for name in ("scan_period", "replan_period"):
            value = getattr(self, name)
            if value < drive.control_period * (1 - 1e-9):
                raise InputError(
                    f"{name} {value:g} s is faster than the control rate: it must be >= the "
                    f"control period {drive.control_period:g} s"
                )
