"""Drive one path headless in MuJoCo and judge it: reached, stuck, flipped, timeout, ...

:func:`drive` builds (or takes) the scene of a world, refines the path around the small
obstacles of its corridor (:mod:`sim.local`, unless ``DriveConfig.local`` is None), sets the
robot down at the path's start facing along it, lets it settle, then runs pure pursuit
(:mod:`sim.control`) at ``control_period`` until one verdict of :data:`sim.outcomes.VERDICTS`
holds. The checks run in this order at every control step:

1. ``unstable``: MuJoCo raised a warning (it resets the state on a bad acceleration) or the state
   is not finite;
2. ``flipped``: the chassis' up axis is more than ``tilt_limit`` from vertical;
3. ``left_map``: the robot's centre is within ``map_margin`` of the height field's edge;
4. ``reached``: the robot is within ``goal_tolerance`` of the goal, having followed the path to
   within ``3 * goal_tolerance`` of its end;
5. ``stuck``: the progress along the path grew by less than ``stuck_progress`` in the last
   ``stuck_time`` seconds;
6. ``timeout``: the time limit is spent.

``error`` is the seventh verdict, given only by :func:`sim.batch.drive_batch` to a rollout whose
worker raised or died. The verdicts and trace keys are defined once, in :mod:`sim.outcomes`.

Vegetation acts through the force law of :class:`learch.terrain.vegetation.VegetationDrag`,
applied to the chassis through ``xfrc_applied`` at ground level under its centre of mass (like
a rolling resistance, so it does not pitch the robot). The force is refreshed at every control
step where that is numerically stable and at every physics step where the vegetation is stiffer.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from learch.errors import InputError
from learch.terrain.vegetation import vegetation_resistance
from learch.world.world import World
from sim import constants as C
from sim.configs import DriveConfig, PhysicsConfig
from sim.control import PurePursuit, SmoothPath, check_path, smooth_path
from sim.local import obstacle_cost, refine_path
from sim.outcomes import TRACE_KEYS
from sim.robot import RobotIds, pose_on_ground
from sim.scene import build_scene, terrain_extent

logger = logging.getLogger(__name__)

Replan = Callable[[float, float, float, float], SmoothPath | None]
"""A replanning hook for :func:`drive`: called as ``replan(t, x, y, yaw)`` (s, m, m, rad) every
``replan_period`` seconds of driving, it returns the path to follow from now on, made with
:func:`prepare_path`, or None to keep the current one."""

_TRACE_WIDTH = {"pos": 3, "quat_wxyz": 4, "wheel_torque": 4}


@dataclass(frozen=True, eq=False)
class Rollout:
    """The outcome of driving one path.

    ``trace`` maps each of :data:`sim.outcomes.TRACE_KEYS` to an array sampled every
    ``record_period``:
    ``t (N,)`` s, ``pos (N, 3)`` m, ``quat_wxyz (N, 4)``, ``speed (N,)`` m/s (horizontal),
    ``tilt (N,)`` rad, ``wheel_torque (N, 4)`` N m (in :data:`sim.constants.WHEELS` order),
    ``energy (N,)`` J (cumulative actuator work, the integral of sum |torque * wheel speed|) and
    ``distance (N,)`` m (cumulative horizontal distance driven). The last sample is the moment
    the verdict was decided.
    """

    verdict: str
    """One of :data:`sim.outcomes.VERDICTS`."""
    time_s: float
    """Simulated time until the verdict, seconds."""
    distance_m: float
    """Horizontal distance driven, metres."""
    energy_j: float
    """Actuator work, joules."""
    message: str = ""
    """Why the verdict was given, in words."""
    trace: dict[str, np.ndarray] = field(default_factory=dict)
    """Samples over time; see the class docstring."""

    def to_json(self) -> dict:
        """A JSON-safe dict of everything but the trace."""
        return {
            "verdict": self.verdict,
            "time_s": float(self.time_s),
            "distance_m": float(self.distance_m),
            "energy_j": float(self.energy_j),
            "message": self.message,
        }


def empty_trace() -> dict[str, np.ndarray]:
    """A trace with no samples (arrays of length 0 with the right widths)."""
    return {k: np.zeros((0, _TRACE_WIDTH[k]) if k in _TRACE_WIDTH else 0) for k in TRACE_KEYS}


def check_inside(world: World, xy: np.ndarray, margin: float) -> None:
    xmin, ymin, xmax, ymax = terrain_extent(world)
    out = (
        (xy[:, 0] < xmin + margin)
        | (xy[:, 0] > xmax - margin)
        | (xy[:, 1] < ymin + margin)
        | (xy[:, 1] > ymax - margin)
    )
    if out.any():
        i = int(np.flatnonzero(out)[0])
        raise InputError(
            f"path_xy point {i} {xy[i].tolist()} lies outside the drivable map "
            f"x in [{xmin + margin}, {xmax - margin}], y in [{ymin + margin}, {ymax - margin}] m"
        )


def _start_pose(world: World, path) -> tuple[np.ndarray, np.ndarray]:
    x, y = path.xyz[0, :2]
    k = min(round(1.0 / path.spacing), len(path.s) - 1)
    dx, dy = path.xyz[k, :2] - path.xyz[0, :2]
    yaw = math.atan2(dy, dx) if k > 0 else 0.0
    e = 0.3
    zx = world.height_at(np.array([[x + e, y], [x - e, y]]))
    zy = world.height_at(np.array([[x, y + e], [x, y - e]]))
    normal = np.array([-(zx[0] - zx[1]) / (2 * e), -(zy[0] - zy[1]) / (2 * e), 1.0])
    ground = np.array([x, y, float(world.height_at(np.array([x, y])))])
    return pose_on_ground(normal / np.linalg.norm(normal), ground, yaw)


def drive(
    world: World,
    path_xy: np.ndarray,
    config: DriveConfig | None = None,
    seed: int = 0,
    scene: mujoco.MjModel | None = None,
    replan: Replan | None = None,
    replan_period: float = 1.0,
) -> Rollout:
    """Drive ``path_xy`` on ``world`` and return the verdict and the trace.

    Parameters
    ----------
    world : learch.world.world.World
    path_xy : (K, 2) float64, metres
        The path, K >= 2, every point inside the map. Unless ``config.local`` is None, it is
        first refined around the small obstacles of its corridor (:func:`sim.local.refine_path`).
    config : DriveConfig, optional
    seed : int
        Seed of the scene (which rocks are loose) when ``scene`` is None. The physics itself is
        deterministic: the same inputs give the same rollout.
    scene : mujoco.MjModel, optional
        A model from :func:`sim.scene.build_scene` of the same world, to reuse across rollouts,
        built with ``physics=config.physics`` (its timestep and wheel contacts are checked).
        It is not modified.
    replan : callable, optional
        A :data:`Replan` hook (receding-horizon navigation, :mod:`sim.navigate`). When it
        returns a new path, the robot follows that one: the goal is its end, progress is
        measured along it (the ``stuck`` window carries on), and the time limit grows to that
        of the distance driven so far plus the new path's length if that is longer.
    replan_period : float
        Seconds between calls of ``replan``, at least ``config.control_period``.

    Returns
    -------
    Rollout

    Raises
    ------
    InputError
        If the path is malformed or leaves the map, or ``scene`` holds no robot or was built
        with another timestep or other wheel contacts than ``config.physics``.
    """
    config = DriveConfig() if config is None else config
    if not isinstance(config, DriveConfig):
        raise InputError(f"config must be a DriveConfig, got {type(config).__name__}")
    if not isinstance(world, World):
        raise InputError(f"world must be a learch.world.world.World, got {type(world).__name__}")
    xy = check_path(path_xy)
    check_inside(world, xy, config.map_margin)
    if replan is not None and not replan_period >= config.control_period:
        raise InputError(
            f"replan_period must be >= the control period {config.control_period:g} s, got "
            f"{replan_period!r}"
        )
    model = (
        build_scene(
            world,
            loose_rocks=config.loose_rocks,
            seed=seed,
            visuals=False,
            physics=config.physics,
        )
        if scene is None
        else scene
    )
    try:
        ids = RobotIds.of(model)
        hfield = model.hfield(C.TERRAIN_HFIELD)
    except KeyError as exc:
        raise InputError(f"scene is not a roughnav scene: {exc}") from None
    built = scene_physics(model)
    wanted = config.physics
    if (built.timestep, built.wheel_contact) != (wanted.timestep, wanted.wheel_contact):
        raise InputError(
            f"scene was built with a {built.timestep:g} s step and {built.wheel_contact} wheel "
            f"contacts, the config asks for {wanted.timestep:g} s and {wanted.wheel_contact}: "
            "build it with build_scene(..., physics=config.physics)"
        )
    if (int(hfield.nrow[0]), int(hfield.ncol[0])) != world.shape:
        raise InputError(
            f"scene's terrain has {hfield.nrow[0]} x {hfield.ncol[0]} samples, the world "
            f"{world.shape[0]} x {world.shape[1]}: the scene was built from another world"
        )
    field, cost = world_fields(world, config)
    path = prepare_path(world, xy, config, cost=cost)
    with _warnings_to_log():
        return _Run(model, ids, world, path, config, field, replan, replan_period).run()


def prepare_path(
    world: World, path_xy: np.ndarray, config: DriveConfig, cost: np.ndarray | None = None
) -> SmoothPath:
    """The path :func:`drive` follows for ``path_xy``: refined by the local planner (unless
    ``config.local`` is None; ``cost`` is its :func:`sim.local.obstacle_cost`, to reuse it),
    then smoothed and lifted onto the terrain (:func:`sim.control.smooth_path`)."""
    xy = check_path(path_xy)
    if config.local is not None:
        xy = refine_path(world, xy, config.local, cost=cost)
    return smooth_path(xy, world, config.control)


_FIELDS: dict[tuple, tuple] = {}
"""Per-process cache of the world-wide fields of the last world driven (see world_fields)."""


def world_fields(world: World, config: DriveConfig) -> tuple[np.ndarray, np.ndarray | None]:
    """The vegetation resistance field of ``world`` and the local planner's obstacle cost
    (None without a local planner), computed once per world and settings in a process.

    A batch sends each of its rollouts its own copy of the world, so the cache is keyed by the
    world's content (:func:`sim.batch.world_key`), not by the object; the arrays are read-only.
    """
    from sim.batch import world_key

    key = (world_key(world), config.vegetation, config.local)
    fields = _FIELDS.get(key)
    if fields is None:
        _FIELDS.clear()
        field = vegetation_resistance(world, config.vegetation)
        cost = None if config.local is None else obstacle_cost(world, config.local)
        for array in (field, cost):
            if array is not None:
                array.setflags(write=False)
        fields = _FIELDS[key] = (field, cost)
    return fields


def scene_physics(model: mujoco.MjModel) -> PhysicsConfig:
    """The :class:`sim.configs.PhysicsConfig` a compiled roughnav scene was built with."""
    try:
        model.geom(C.WHEEL_SPHERES[0])
        contact = "sphere"
    except KeyError:
        contact = "cylinder"
    return PhysicsConfig(
        timestep=float(model.opt.timestep),
        wheel_contact=contact,
        iterations=int(model.opt.iterations),
        tolerance=float(model.opt.tolerance),
        sensors=not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_SENSOR,
    )


@contextlib.contextmanager
def _warnings_to_log():
    """Route MuJoCo's warnings to :mod:`logging` (not stderr and ``MUJOCO_LOG.TXT``) meanwhile."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda text: logger.warning("MuJoCo: %s", text.strip()))
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


class _Run:
    """The state of one rollout; :meth:`run` steps it to a verdict."""

    def __init__(
        self,
        model,
        ids: RobotIds,
        world: World,
        path,
        config: DriveConfig,
        field: np.ndarray,
        replan: Replan | None = None,
        replan_period: float = 1.0,
    ) -> None:
        self.m, self.ids, self.world, self.path, self.cfg = model, ids, world, path, config
        self.replan, self.replan_period = replan, replan_period
        self.d = mujoco.MjData(model)
        self.pursuit = PurePursuit(path, config.control)
        self.field = field
        self.dt = float(model.opt.timestep)
        self.n_sub = max(round(config.control_period / self.dt), 1)
        self.mass = float(model.body_subtreemass[ids.base_body])
        drag = config.vegetation
        # Refreshing the drag once per control step is stable while its stiffness, times the
        # control period, stays well under the robot's mass; above that it is refreshed at
        # every physics step.
        self.slow_refresh = (
            self.mass / (2.0 * self.n_sub * self.dt) / max(drag.stiffness(1.0), 1e-12)
        )
        xmin, ymin, xmax, ymax = terrain_extent(world)
        mg = config.map_margin
        self.box = (xmin + mg, ymin + mg, xmax - mg, ymax - mg)
        self.limit = config.limit_for(path.length)
        self.wheels = slice(ids.wheel_qvel[0], ids.wheel_qvel[0] + 4)
        self.acts = slice(ids.actuators[0], ids.actuators[0] + 4)

    def _place(self) -> None:
        pos, quat = _start_pose(self.world, self.path)
        q = self.ids.qpos
        self.d.qpos[q : q + 3] = pos
        self.d.qpos[q + 3 : q + 7] = quat
        mujoco.mj_forward(self.m, self.d)
        settle = round(self.cfg.settle_time / self.dt)
        if settle:
            mujoco.mj_step(self.m, self.d, nstep=settle)
        self.d.time = 0.0

    def _drag(self, resistance: float) -> None:
        """Set the vegetation force on the chassis for the current velocity."""
        d, b, v0 = self.d, self.ids.base_body, self.ids.qvel
        vx, vy, vz = d.qvel[v0], d.qvel[v0 + 1], d.qvel[v0 + 2]
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        if speed < 1e-9:
            d.xfrc_applied[b] = 0.0
            return
        f = -self.cfg.vegetation.force(resistance, speed) / speed
        fx, fy, fz = f * vx, f * vy, f * vz
        # Lever arm from the centre of mass to the ground point below it (along the body's -z).
        up = d.xmat[b]
        rx, ry, rz = -C.BASE_HEIGHT * up[2], -C.BASE_HEIGHT * up[5], -C.BASE_HEIGHT * up[8]
        com = d.xipos[b]
        rx += d.xpos[b][0] - com[0]
        ry += d.xpos[b][1] - com[1]
        rz += d.xpos[b][2] - com[2]
        d.xfrc_applied[b] = (fx, fy, fz, ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx)

    def run(self) -> Rollout:
        cfg, m, d, ids = self.cfg, self.m, self.d, self.ids
        self._place()
        n_rec = int(self.limit / cfg.record_period) + 3
        rec = {
            k: np.zeros((n_rec, _TRACE_WIDTH[k]) if k in _TRACE_WIDTH else n_rec)
            for k in TRACE_KEYS
        }
        # Views into MjData, read with tolist(): far cheaper than element indexing.
        qpos = d.qpos[ids.qpos : ids.qpos + 7]
        qvel = d.qvel[ids.qvel : ids.qvel + 3]
        torque, wheel_speed = d.actuator_force[self.acts], d.qvel[self.wheels]
        ctrl = d.ctrl
        a_fl, a_fr, a_rl, a_rr = ids.actuators
        field = self.field.tolist()
        rows, cols = self.field.shape
        x0, y0 = self.world.origin
        res = self.world.resolution
        goal_x, goal_y = (float(g) for g in self.path.goal)
        near_end = self.path.length - 3.0 * cfg.goal_tolerance
        ctrl_period = self.n_sub * self.dt
        rec_every = max(round(cfg.record_period / ctrl_period), 1)
        replan_every = 0 if self.replan is None else max(round(self.replan_period / ctrl_period), 1)
        xmin, ymin, xmax, ymax = self.box
        energy = distance = 0.0
        best, best_t = self.pursuit.progress, 0.0
        done = 0.0  # progress made along the paths followed before the current one, metres
        last_x, last_y = qpos[0], qpos[1]
        n = step = 0
        drag_on = False
        verdict, message = "timeout", f"time limit of {self.limit:.1f} s spent"
        while True:
            t = step * ctrl_period
            x, y, z, qw, qx, qy, qz = qpos.tolist()
            vx, vy, _ = qvel.tolist()
            speed = math.hypot(vx, vy)
            tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy))))
            distance += math.hypot(x - last_x, y - last_y)
            last_x, last_y = x, y
            if step % rec_every == 0 and n < n_rec - 1:
                self._record(rec, n, t, speed, tilt, energy, distance)
                n += 1
                warned = d.warning.number.any()
            else:
                warned = False
            # --- verdicts ------------------------------------------------------------------
            # MuJoCo resets the state (time included) on a bad acceleration: a clock that went
            # back is caught at once, other warnings at the next trace sample.
            if warned or d.time < t - 0.5 * self.dt or not math.isfinite(x + y + z + speed):
                names = [mujoco.mjtWarning(i).name for i, k in enumerate(d.warning.number) if k]
                verdict, message = "unstable", f"MuJoCo: {', '.join(names) or 'non-finite state'}"
                break
            if tilt > cfg.tilt_limit:
                verdict = "flipped"
                message = (
                    f"tilt {math.degrees(tilt):.0f} deg over {math.degrees(cfg.tilt_limit):.0f}"
                )
                break
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                verdict, message = "left_map", f"left the map at ({x:.1f}, {y:.1f}) m"
                break
            yaw = math.atan2(2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qy * qy + qz * qz))
            if replan_every and step and step % replan_every == 0:
                new_path = self.replan(t, x, y, yaw)
                if new_path is not None:
                    # Progress carries on along the new path: the stuck window goes on.
                    done += self.pursuit.progress
                    self._switch(new_path, distance)
                    goal_x, goal_y = (float(g) for g in self.path.goal)
                    near_end = self.path.length - 3.0 * cfg.goal_tolerance
                    message = f"time limit of {self.limit:.1f} s spent"
                    grow = int(self.limit / cfg.record_period) + 3 - n_rec
                    if grow > 0:
                        rec = {
                            k: np.concatenate([a, np.zeros_like(a[:grow])]) for k, a in rec.items()
                        }
                        n_rec += grow
            wl, wr = self.pursuit.command(x, y, yaw, speed)
            progress = self.pursuit.progress
            to_goal = math.hypot(goal_x - x, goal_y - y)
            if to_goal <= cfg.goal_tolerance and progress >= near_end:
                verdict, message = "reached", f"{to_goal:.2f} m from the goal"
                break
            if progress + done >= best + cfg.stuck_progress:
                best, best_t = progress + done, t
            elif t - best_t >= cfg.stuck_time:
                verdict = "stuck"
                message = (
                    f"less than {cfg.stuck_progress} m of progress in {cfg.stuck_time} s "
                    f"at {progress:.1f} of {self.path.length:.1f} m"
                )
                break
            if t >= self.limit:
                break
            # --- actuate and step ----------------------------------------------------------
            ctrl[a_fl] = ctrl[a_rl] = wl
            ctrl[a_fr] = ctrl[a_rr] = wr
            r = min(max(int((y - y0) / res), 0), rows - 1)
            c = min(max(int((x - x0) / res), 0), cols - 1)
            resistance = field[r][c]
            if resistance <= 0.0:
                if drag_on:
                    d.xfrc_applied[ids.base_body] = 0.0
                    drag_on = False
                mujoco.mj_step(m, d, nstep=self.n_sub)
            elif resistance <= self.slow_refresh:
                self._drag(resistance)
                drag_on = True
                mujoco.mj_step(m, d, nstep=self.n_sub)
            else:
                drag_on = True
                for _ in range(self.n_sub):
                    self._drag(resistance)
                    mujoco.mj_step(m, d)
            f0, f1, f2, f3 = torque.tolist()
            w0, w1, w2, w3 = wheel_speed.tolist()
            energy += (abs(f0 * w0) + abs(f1 * w1) + abs(f2 * w2) + abs(f3 * w3)) * ctrl_period
            step += 1
        t = step * ctrl_period
        if n == 0 or rec["t"][n - 1] != t:
            n = min(n, n_rec - 1)
            self._record(rec, n, t, speed, tilt, energy, distance)
            n += 1
        trace = {k: a[:n].copy() for k, a in rec.items()}
        return Rollout(verdict, t, distance, energy, message, trace)

    def _switch(self, path: SmoothPath, distance: float) -> None:
        """Follow ``path`` from now on (a :data:`Replan` hook's answer)."""
        if not isinstance(path, SmoothPath):
            raise InputError(f"a replan hook must return a SmoothPath or None, got {path!r}")
        self.path = path
        self.pursuit = PurePursuit(path, self.cfg.control)
        self.limit = max(self.limit, self.cfg.limit_for(distance + path.length))

    def _record(self, rec, n, t, speed, tilt, energy, distance) -> None:
        q, d = self.ids.qpos, self.d
        rec["t"][n] = t
        rec["pos"][n] = d.qpos[q : q + 3]
        rec["quat_wxyz"][n] = d.qpos[q + 3 : q + 7]
        rec["speed"][n] = speed
        rec["tilt"][n] = tilt
        rec["wheel_torque"][n] = d.actuator_force[self.acts]
        rec["energy"][n] = energy
        rec["distance"][n] = distance


def error_rollout(message: str) -> Rollout:
    """The ``error`` verdict of a rollout whose worker failed, with an empty trace."""
    return Rollout("error", 0.0, 0.0, 0.0, message, empty_trace())
