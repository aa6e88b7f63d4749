"""The wheeled robot: loading its MJCF, attaching it to a scene, and looking its ids up by name.

The robot is a skid-steer, four-wheel platform with the public dimensions of a Clearpath Husky
(``assets/husky.xml``; see that file for the physical parameters and their rationale). It is
attached to a scene with :meth:`mujoco.MjSpec.attach` under the prefix
:data:`sim.constants.ROBOT_PREFIX`; every name the code uses is in :mod:`sim.constants`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from learch.errors import InputError
from sim import constants as C


def robot_spec() -> mujoco.MjSpec:
    """A fresh :class:`mujoco.MjSpec` of the robot, parsed from ``assets/husky.xml``."""
    return mujoco.MjSpec.from_file(str(C.ROBOT_XML))


def attach_robot(spec: mujoco.MjSpec) -> None:
    """Attach the robot to ``spec``'s world body, its names prefixed by ``ROBOT_PREFIX``.

    The scene keeps its own ``<option>`` (the child's options are not carried over by an attach),
    so the scene must set the timestep and integrator the robot was tuned for, which
    :func:`copy_robot_options` does.
    """
    robot = robot_spec()
    copy_robot_options(spec, robot)
    spec.attach(robot, frame=spec.worldbody.add_frame(), prefix=C.ROBOT_PREFIX)


def copy_robot_options(spec: mujoco.MjSpec, robot: mujoco.MjSpec | None = None) -> None:
    """Copy the timestep and integrator of the robot's MJCF into ``spec``'s options."""
    robot = robot_spec() if robot is None else robot
    spec.option.timestep = robot.option.timestep
    spec.option.integrator = robot.option.integrator


@dataclass(frozen=True)
class RobotIds:
    """Addresses of the robot's state in a compiled scene, looked up once by name."""

    base_body: int
    """Body id of the chassis."""
    qpos: int
    """Address of the free joint in ``qpos`` (x, y, z, qw, qx, qy, qz)."""
    qvel: int
    """Address of the free joint in ``qvel`` (world linear velocity, local angular velocity)."""
    wheel_qvel: tuple[int, int, int, int]
    """Addresses of the wheel joints in ``qvel``, consecutive, in :data:`sim.constants.WHEELS`
    order."""
    actuators: tuple[int, int, int, int]
    """Actuator ids of the wheels (ctrl in rad/s), consecutive, in ``WHEELS`` order."""

    @classmethod
    def of(cls, model: mujoco.MjModel) -> RobotIds:
        """Look every id up in ``model`` by its name from :mod:`sim.constants`."""
        root = model.joint(C.ROOT_JOINT)
        wheel_qvel = tuple(int(model.joint(name).dofadr[0]) for name in C.WHEEL_JOINTS)
        actuators = tuple(int(model.actuator(name).id) for name in C.WHEEL_ACTUATORS)
        for name, ids in (("wheel joints", wheel_qvel), ("wheel actuators", actuators)):
            if ids != tuple(range(ids[0], ids[0] + 4)):
                raise InputError(f"the robot's {name} must be consecutive, in WHEELS order: {ids}")
        return cls(
            base_body=int(model.body(C.BASE_BODY).id),
            qpos=int(root.qposadr[0]),
            qvel=int(root.dofadr[0]),
            wheel_qvel=wheel_qvel,
            actuators=actuators,
        )


def yaw_of(quat_wxyz: np.ndarray) -> float:
    """Heading (rad, counter-clockwise from +x) of a body's forward axis projected on the ground.

    Examples
    --------
    >>> round(yaw_of(np.array([math.cos(0.3), 0.0, 0.0, math.sin(0.3)])), 6)
    0.6
    """
    w, x, y, z = (float(v) for v in quat_wxyz)
    return math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))


def tilt_of(quat_wxyz: np.ndarray) -> float:
    """Angle (rad) between a body's up axis and the world's +z, in [0, π].

    Examples
    --------
    >>> round(tilt_of(np.array([math.cos(0.25), math.sin(0.25), 0.0, 0.0])), 6)
    0.5
    """
    x, y = float(quat_wxyz[1]), float(quat_wxyz[2])
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)
    return math.acos(max(-1.0, min(1.0, cos_tilt)))


def pose_on_ground(
    normal: np.ndarray, ground_xyz: np.ndarray, yaw: float, clearance: float = 0.02
) -> tuple[np.ndarray, np.ndarray]:
    """Pose of the base that rests the robot on ground of unit ``normal`` at ``ground_xyz``.

    The chassis' up axis is aligned with ``normal`` and its forward axis points along ``yaw``
    projected onto the ground plane; the base origin sits :data:`sim.constants.BASE_HEIGHT` plus
    ``clearance`` (m) above ``ground_xyz`` along the normal, so the robot drops onto its wheels.

    Parameters
    ----------
    normal : (3,) float64
        Upward unit normal of the ground.
    ground_xyz : (3,) float64, metres
        The ground point under the robot's centre.
    yaw : float, rad
        Desired heading.
    clearance : float, metres
        Gap left between the wheels and the ground.

    Returns
    -------
    pos : (3,) float64, metres
    quat_wxyz : (4,) float64

    Examples
    --------
    >>> pos, quat = pose_on_ground(np.array([0.0, 0, 1]), np.zeros(3), 0.0, clearance=0.0)
    >>> pos.tolist(), quat.round(6).tolist()
    ([0.0, 0.0, 0.26], [1.0, 0.0, 0.0, 0.0])
    """
    up = np.asarray(normal, dtype=np.float64)
    up = up / np.linalg.norm(up)
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    forward = heading - up * (heading @ up)
    forward /= np.linalg.norm(forward)
    left = np.cross(up, forward)
    rot = np.column_stack([forward, left, up])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.ravel())
    pos = np.asarray(ground_xyz, dtype=np.float64) + up * (C.BASE_HEIGHT + clearance)
    return pos, quat
