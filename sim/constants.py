"""Every MJCF name the simulator uses: the robot's (``assets/husky.xml``) and the scene's.

Code looks MuJoCo ids up by these names (``model.body(BASE_BODY).id``), never by index. The robot
is attached to a scene under :data:`ROBOT_PREFIX`, so the names below carry that prefix; the
unprefixed names are those written in ``assets/husky.xml``.
"""

from __future__ import annotations

from pathlib import Path

ROBOT_XML = Path(__file__).resolve().parent.parent / "assets" / "husky.xml"
"""The robot's MJCF file."""

ROBOT_PREFIX = "husky/"
"""Prefix of every robot element once attached to a scene."""


def _robot(name: str) -> str:
    return ROBOT_PREFIX + name


# --- robot -----------------------------------------------------------------------------------
ROOT_JOINT = _robot("root")
"""Free joint of the base: qpos ``[x, y, z, qw, qx, qy, qz]``, qvel ``[v world, ω local]``."""
BASE_BODY = _robot("base_link")
"""The chassis body; vegetation drag is applied to it through ``xfrc_applied``."""
CHASSIS_GEOM = _robot("chassis")
"""The chassis collision box (with bumpers), 0.99 x 0.40 x 0.26 m."""
IMU_SITE = _robot("imu")
"""The IMU site at the chassis centre."""
CHASE_CAMERA = _robot("chase")
"""A camera that follows the robot, for offscreen renders."""

WHEELS = ("front_left", "front_right", "rear_left", "rear_right")
"""Wheel order of every per-wheel array (actuators, joints, torques)."""
WHEEL_JOINTS = tuple(_robot(f"{w}_wheel") for w in WHEELS)
"""Hinge joints of the wheels, in :data:`WHEELS` order."""
WHEEL_GEOMS = tuple(_robot(f"{w}_wheel") for w in WHEELS)
"""Cylinder geoms of the wheels, in :data:`WHEELS` order."""
WHEEL_SPHERES = tuple(_robot(f"{w}_wheel_sphere") for w in WHEELS)
"""With sphere wheel contacts only: the spheres that touch the terrain, in :data:`WHEELS` order."""
WHEEL_BODIES = tuple(_robot(f"{w}_wheel_link") for w in WHEELS)
"""Bodies of the wheels, in :data:`WHEELS` order."""
WHEEL_ACTUATORS = tuple(_robot(w) for w in WHEELS)
"""Velocity actuators of the wheels (ctrl in rad/s), in :data:`WHEELS` order."""
LEFT_WHEELS = (0, 2)
"""Indices into :data:`WHEELS` of the left side."""
RIGHT_WHEELS = (1, 3)
"""Indices into :data:`WHEELS` of the right side."""

IMU_ACCEL = _robot("imu_accel")
"""Accelerometer at :data:`IMU_SITE` (3 values, m/s^2, site frame, gravity included)."""
IMU_GYRO = _robot("imu_gyro")
"""Gyroscope at :data:`IMU_SITE` (3 values, rad/s, site frame)."""
IMU_QUAT = _robot("imu_quat")
"""Orientation of :data:`IMU_SITE` (4 values, wxyz, world frame)."""
IMU_VEL = _robot("imu_vel")
"""Velocimeter at :data:`IMU_SITE` (3 values, m/s, site frame)."""
WHEEL_VEL_SENSORS = tuple(_robot(f"{w}_wheel_vel") for w in WHEELS)
"""Wheel speed sensors (rad/s), in :data:`WHEELS` order."""
WHEEL_TORQUE_SENSORS = tuple(_robot(f"{w}_torque") for w in WHEELS)
"""Wheel torque sensors (actuator force, N m), in :data:`WHEELS` order."""

# --- robot geometry (must match assets/husky.xml) ----------------------------------------------
WHEEL_RADIUS = 0.165
"""Wheel radius, metres."""
TRACK = 0.555
"""Distance between the left and right wheel centres, metres."""
WHEELBASE = 0.512
"""Distance between the front and rear axles, metres."""
BASE_HEIGHT = 0.26
"""Height of the base origin above flat ground when the robot rests on its wheels, metres."""
MAX_WHEEL_SPEED = 7.0
"""Control range of the wheel velocity actuators, rad/s."""

# --- scene -----------------------------------------------------------------------------------
TERRAIN_HFIELD = "terrain"
"""The height-field asset made from the world's elevation."""
TERRAIN_GEOM = "terrain"
"""The geom that places :data:`TERRAIN_HFIELD` in the world."""
ROCK_PREFIX = "rock_"
"""Rocks are named ``rock_{i:04d}`` (mesh and geom); loose ones also have a body of that name."""
PLANT_PREFIX = "plant_"
"""Vegetation visuals are named ``plant_{i:04d}_stem`` and ``plant_{i:04d}_canopy``."""

# Collision bits: the robot and loose rocks (type 1, affinity 1) touch everything solid;
# the terrain and fixed rocks (type 2, affinity 1) touch only those; visuals touch nothing.
SOLID_CONTYPE, SOLID_CONAFFINITY = 1, 1
STATIC_CONTYPE, STATIC_CONAFFINITY = 2, 1
# With sphere wheel contacts (sim.configs.PhysicsConfig.wheel_contact), each wheel is split in
# two: a sphere that touches only the terrain (type 4: the terrain's affinity gains bit 4) and
# the cylinder, which touches only rocks (type 8: every rock's affinity gains bit 8).
TERRAIN_PROBE_BIT = 4
ROCK_PROBE_BIT = 8
WHEEL_SPHERE_GROUP = 4
"""Geom group of the wheels' terrain spheres (hidden in the viewer by default)."""
VISUAL_GROUP = 3
"""Geom group of the non-colliding vegetation visuals (toggle in the viewer with key 3)."""


def rock_name(i: int) -> str:
    """Name of rock ``i`` (mesh, geom and, for loose rocks, body)."""
    return f"{ROCK_PREFIX}{i:04d}"


def plant_name(i: int, part: str) -> str:
    """Name of a visual ``part`` (``"stem"`` or ``"canopy"``) of plant ``i``."""
    return f"{PLANT_PREFIX}{i:04d}_{part}"
