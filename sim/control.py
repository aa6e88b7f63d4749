"""Path following for a skid-steer robot: a smoothed, terrain-lifted path and pure pursuit.

:func:`smooth_path` resamples a polyline every ``spacing`` metres, smooths it with a Gaussian of
``smoothing`` metres (the end points stay put), lifts it onto the terrain and plans a speed
profile: at most ``cruise_speed``, at most ``sqrt(lateral_accel / |curvature|)`` in bends, and
decelerating at ``decel`` towards the goal. :class:`PurePursuit` steers towards the point one
lookahead distance ahead along the path (curvature ``2 sin(alpha) / L``), and
:func:`diff_drive` mixes speed and yaw rate into wheel speeds.

Skid steering turns by dragging the wheels sideways, so the robot yaws much less than a
differential drive would for the same wheel speed difference; the mixing therefore uses an
effective track ``skid_factor`` times the geometric one (measured for the robot of
``assets/husky.xml`` on ground of friction 0.8: about 5 to 7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from learch.checks import check_polyline
from learch.errors import InputError
from learch.world.world import World
from sim import constants as C


@dataclass(frozen=True)
class PursuitConfig:
    """Parameters of the path follower. Every field has a unit; the defaults run."""

    cruise_speed: float = 1.0
    """Top speed on straight ground, m/s (the Husky's rated maximum)."""
    lookahead: float = 1.2
    """Lookahead distance at standstill, metres."""
    lookahead_time: float = 1.0
    """Lookahead added per m/s of speed, seconds."""
    lateral_accel: float = 0.25
    """Centripetal acceleration allowed in bends, m/s^2."""
    decel: float = 0.5
    """Deceleration towards the goal, m/s^2."""
    min_speed: float = 0.15
    """Floor of the speed profile before the goal, m/s."""
    turn_in_place: float = 1.0
    """Heading error beyond which the robot stops and turns on the spot, rad."""
    turn_gain: float = 1.5
    """Yaw rate commanded per rad of heading error when turning on the spot, 1/s."""
    skid_factor: float = 5.0
    """Effective track of the skid-steer as a multiple of the geometric track, 1."""
    spacing: float = 0.1
    """Resampling step of the path, metres."""
    smoothing: float = 1.0
    """Standard deviation of the Gaussian that smooths the path, metres (0 for none)."""

    def __post_init__(self) -> None:
        for name in (
            "cruise_speed",
            "lookahead",
            "lateral_accel",
            "decel",
            "turn_in_place",
            "turn_gain",
            "skid_factor",
            "spacing",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InputError(f"PursuitConfig.{name} must be a finite number > 0, got {value!r}")
        for name in ("lookahead_time", "min_speed", "smoothing"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise InputError(
                    f"PursuitConfig.{name} must be a finite number >= 0, got {value!r}"
                )


@dataclass(frozen=True, eq=False)
class SmoothPath:
    """A path resampled every ``spacing`` metres, lifted to the terrain, with a speed profile."""

    xyz: np.ndarray
    """(K, 3) float64, metres: the points, z on the ground."""
    s: np.ndarray
    """(K,) float64, metres: arc length (horizontal) of each point from the start."""
    curvature: np.ndarray
    """(K,) float64, 1/m: signed curvature, positive to the left."""
    speed: np.ndarray
    """(K,) float64, m/s: the planned speed at each point."""
    spacing: float
    """Arc length between consecutive points (at most the configured spacing), metres."""

    @property
    def length(self) -> float:
        """Horizontal length of the path, metres."""
        return float(self.s[-1])

    @property
    def goal(self) -> np.ndarray:
        """(2,) float64: the last point's (x, y), metres."""
        return self.xyz[-1, :2]


def check_path(path_xy: np.ndarray, name: str = "path_xy") -> np.ndarray:
    """``path_xy`` as a ``(K >= 2, 2)`` float64 array (:func:`learch.checks.check_polyline`)."""
    return check_polyline(path_xy, name, min_points=2)


def _resample(xy: np.ndarray, spacing: float) -> np.ndarray:
    seg = np.hypot(*np.diff(xy, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-9])
    xy, s = xy[keep], np.concatenate([[0.0], np.cumsum(seg[seg > 1e-9])])
    if s[-1] <= 0:
        return xy[[0, 0]]
    n = max(math.ceil(s[-1] / spacing - 1e-9), 1) + 1
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, xy[:, 0]), np.interp(t, s, xy[:, 1])])


def smooth_path(
    path_xy: np.ndarray, world: World | None = None, config: PursuitConfig | None = None
) -> SmoothPath:
    """Resample, smooth and lift ``path_xy`` and plan its speed profile (see the module doc).

    Parameters
    ----------
    path_xy : (K, 2) float64, metres
        The path's vertices, K >= 2.
    world : World, optional
        Terrain to lift the path onto; without it z is 0.
    config : PursuitConfig, optional

    Returns
    -------
    SmoothPath

    Examples
    --------
    >>> p = smooth_path(np.array([[0.0, 0.0], [10.0, 0.0]]))
    >>> round(p.length, 6), p.xyz[-1].tolist(), float(p.speed.max()), float(p.speed[-1])
    (10.0, [10.0, 0.0, 0.0], 1.0, 0.0)
    """
    config = PursuitConfig() if config is None else config
    raw = check_path(path_xy)
    xy = _resample(raw, config.spacing)
    if len(xy) > 2 and config.smoothing > 0:
        sigma = config.smoothing / config.spacing
        pad = math.ceil(4 * sigma) + 1  # gaussian_filter1d truncates at 4 sigma
        # Reflect through the end points, so that the smoothed path keeps them and its end
        # directions.
        head = 2 * xy[0] - xy[1 : pad + 1][::-1]
        tail = 2 * xy[-1] - xy[-pad - 1 : -1][::-1]
        padded = np.vstack([head, xy, tail])
        xy = gaussian_filter1d(padded, sigma, axis=0, mode="nearest")[
            len(head) : len(head) + len(xy)
        ]
        xy = _resample(xy, config.spacing)
        xy[0], xy[-1] = raw[0], raw[-1]
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    z = world.height_at(xy) if world is not None else np.zeros(len(xy))
    curvature = _curvature(xy)
    speed = np.minimum(
        config.cruise_speed, np.sqrt(config.lateral_accel / np.maximum(np.abs(curvature), 1e-9))
    )
    speed = np.maximum(speed, min(config.min_speed, config.cruise_speed))
    to_goal = s[-1] - s
    speed = np.minimum(speed, np.sqrt(2.0 * config.decel * to_goal))
    # Backward pass: brake ahead of slow stretches.
    ds = np.diff(s, append=s[-1])
    for i in range(len(speed) - 2, -1, -1):
        speed[i] = min(speed[i], math.sqrt(speed[i + 1] ** 2 + 2.0 * config.decel * ds[i]))
    spacing = float(s[-1] / (len(s) - 1)) if s[-1] > 0 else config.spacing
    return SmoothPath(
        xyz=np.column_stack([xy, z]), s=s, curvature=curvature, speed=speed, spacing=spacing
    )


def _curvature(xy: np.ndarray) -> np.ndarray:
    if len(xy) < 3:
        return np.zeros(len(xy))
    d1 = np.gradient(xy, axis=0)
    d2 = np.gradient(d1, axis=0)
    num = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return num / np.maximum(np.hypot(d1[:, 0], d1[:, 1]) ** 3, 1e-12)


def diff_drive(
    speed: float, yaw_rate: float, config: PursuitConfig | None = None
) -> tuple[float, float]:
    """Wheel speeds (rad/s) of the left and right side for a body ``speed`` and ``yaw_rate``.

    The effective track is ``skid_factor`` times :data:`sim.constants.TRACK`. If a side would
    exceed :data:`sim.constants.MAX_WHEEL_SPEED`, both are scaled down together, which keeps the
    turning radius.

    Examples
    --------
    >>> diff_drive(0.165, 0.0)
    (1.0, 1.0)
    >>> left, right = diff_drive(0.0, 1.0, PursuitConfig(skid_factor=1.0))
    >>> round(left, 4), round(right, 4)
    (-1.6818, 1.6818)
    """
    config = PursuitConfig() if config is None else config
    half = 0.5 * yaw_rate * C.TRACK * config.skid_factor
    left = (speed - half) / C.WHEEL_RADIUS
    right = (speed + half) / C.WHEEL_RADIUS
    peak = max(abs(left), abs(right))
    if peak > C.MAX_WHEEL_SPEED:
        left, right = left * C.MAX_WHEEL_SPEED / peak, right * C.MAX_WHEEL_SPEED / peak
    return left, right


class PurePursuit:
    """Pure-pursuit tracking of a :class:`SmoothPath`; call :meth:`command` at the control rate.

    The tracker keeps the index of the path point closest to the robot, searched in a window
    around the previous one so that a path that comes back near itself is followed in order.
    ``progress`` is that point's arc length: how far along the path the robot has got.
    """

    def __init__(self, path: SmoothPath, config: PursuitConfig | None = None) -> None:
        self.path = path
        self.config = PursuitConfig() if config is None else config
        self._x = np.ascontiguousarray(path.xyz[:, 0])
        self._y = np.ascontiguousarray(path.xyz[:, 1])
        self._xl, self._yl = self._x.tolist(), self._y.tolist()
        self._speed = path.speed.tolist()
        self._s = path.s.tolist()
        self._window = max(math.ceil(3.0 / path.spacing), 2)
        self._calls = 0
        self.index = 0

    @property
    def progress(self) -> float:
        """Arc length of the closest path point, metres."""
        return self._s[self.index]

    def command(self, x: float, y: float, yaw: float, speed: float) -> tuple[float, float]:
        """Left and right wheel speeds (rad/s) for the robot at ``(x, y)`` (m) heading ``yaw``.

        ``speed`` (m/s) is the robot's current ground speed; it stretches the lookahead.
        """
        cfg = self.config
        self._closest(x, y)
        lookahead = cfg.lookahead + cfg.lookahead_time * max(speed, 0.0)
        target = min(self.index + round(lookahead / self.path.spacing), len(self._xl) - 1)
        dx, dy = self._xl[target] - x, self._yl[target] - y
        distance = math.hypot(dx, dy)
        v = self._speed[self.index]
        if distance < 1e-6:
            return diff_drive(0.0, 0.0, cfg)
        alpha = math.atan2(dy, dx) - yaw
        alpha = math.atan2(math.sin(alpha), math.cos(alpha))
        if abs(alpha) > cfg.turn_in_place:
            return diff_drive(0.0, cfg.turn_gain * alpha, cfg)
        v = max(v, cfg.min_speed)
        curvature = 2.0 * math.sin(alpha) / max(distance, cfg.lookahead)
        v = min(v, math.sqrt(cfg.lateral_accel / max(abs(curvature), 1e-9)))
        return diff_drive(v, v * curvature, cfg)

    def _closest(self, x: float, y: float) -> None:
        """Move :attr:`index` to the path point closest to ``(x, y)``.

        The first call searches the whole path, every tenth call a window around the last
        index; the others walk downhill in distance from it, which costs a few comparisons.
        """
        if self._calls % 10 == 0:
            lo = 0 if self._calls == 0 else max(self.index - self._window // 4, 0)
            hi = len(self._x) if self._calls == 0 else min(self.index + self._window, len(self._x))
            d2 = (self._x[lo:hi] - x) ** 2 + (self._y[lo:hi] - y) ** 2
            self.index = lo + int(np.argmin(d2))
        else:
            xs, ys, i, last = self._xl, self._yl, self.index, len(self._xl) - 1
            best = (xs[i] - x) ** 2 + (ys[i] - y) ** 2
            step = 1
            for step in (1, -1):
                while 0 <= i + step <= last:
                    d2 = (xs[i + step] - x) ** 2 + (ys[i + step] - y) ** 2
                    if d2 > best:
                        break
                    i, best = i + step, d2
            self.index = i
        self._calls += 1
