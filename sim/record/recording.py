"""Rerun recordings of a run: terrain, cost maps, paths and the robot over simulated time.

This is the only module of the project that imports :mod:`rerun`. :func:`record_run` writes one
``.rrd`` file, headless, through a local :class:`rerun.RecordingStream` (no global recording, so
calls are re-entrant and thread-safe), and sends a default blueprint with it.

Entity layout (``docs/recording.md`` has the full table):

- ``world/terrain`` (static ``Mesh3D``), ``world/rocks``, ``world/vegetation`` (``Ellipsoids3D``);
- ``world/cost_layers/<map>``: each cost map draped over the terrain (``Mesh3D``);
- ``world/paths/<key>``: demonstrated and planned paths lifted to the terrain (``LineStrips3D``);
- ``world/rollouts/<planner>/<i>``: the robot pose over time (``Transform3D``), with a static
  ``body`` box and a ``verdict`` label shown from the moment the verdict is decided;
- ``world/driven/<planner>/<i>``: the driven trace, growing over time (``LineStrips3D``);
- ``maps/<map>/image`` and ``maps/<map>/paths/<key>``: each cost map as a north-up image with the
  paths over it; ``legends/<map>``: its colour bar; ``maps/aerial/image``: the aerial image;
- ``scalars/{speed,tilt_deg,wheel_torque,energy}/<planner>/<i>`` and ``logs/<planner>/<i>``;
- with a navigation (:mod:`sim.navigate`): ``maps/navigation/image`` (the known, priced map
  over time, unknown cells grey), ``maps/navigation/route`` and ``world/navigation/route``.

Every rollout starts at 0 s on the one timeline ``sim_time`` in its own entity subtree, so that
scrubbing time drives every robot at once and the planners can be compared side by side.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from learch.errors import InputError
from learch.fileio import atomic_write
from learch.grid import check_cell_size
from learch.world.world import World
from sim.outcomes import VERDICT_COLOURS
from sim.record._arrays import (
    IMPASSABLE_COLOR,
    check_path,
    check_trace,
    colorbar_image,
    cost_to_rgb,
    decimate,
    entity_part,
    key_path,
    lift_path,
    map_cells,
    path_planner,
    planner_colors,
    sample_image,
    terrain_grid,
)

TIMELINE = "sim_time"
"""The one timeline of a recording: seconds since the start of each rollout."""

BODY_SIZE_M = (0.99, 0.67, 0.4)
"""Length, width and height of the robot's body box, metres."""


@dataclass(frozen=True)
class RecordConfig:
    """How a run is drawn and how much of it is kept."""

    max_terrain_side: int = 200
    """Most vertices along each side of the terrain and cost-layer meshes."""
    cost_lift_m: float = 0.15
    """Height of the cost layers above the ground, metres."""
    path_lift_m: float = 0.4
    """Height of the demonstrated and planned paths above the ground, metres."""
    path_step_m: float = 1.0
    """Spacing of the points a path is resampled at before lifting it to the terrain, metres."""
    pose_rate_hz: float = 50.0
    """Most samples per second of simulated time kept for poses and scalars."""
    trail_keyframes: int = 200
    """Most steps of the growing driven trace per rollout (its size grows as the square)."""
    cost_colormap: str = "viridis"
    """Matplotlib colormap of the costs: low cost dark, high cost bright."""
    height_colormap: str = "gist_earth"
    """Matplotlib colormap of the terrain when no aerial image is given."""

    def __post_init__(self) -> None:
        if int(self.max_terrain_side) != self.max_terrain_side or self.max_terrain_side < 2:
            raise InputError(
                f"max_terrain_side must be an integer >= 2, got {self.max_terrain_side!r}"
            )
        if int(self.trail_keyframes) != self.trail_keyframes or self.trail_keyframes < 2:
            raise InputError(
                f"trail_keyframes must be an integer >= 2, got {self.trail_keyframes!r}"
            )
        for name in ("cost_lift_m", "path_lift_m"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise InputError(f"{name} must be a finite number >= 0 m, got {value!r}")
        for name in ("path_step_m", "pose_rate_hz"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise InputError(f"{name} must be a finite number > 0, got {value!r}")
        import matplotlib

        for name in ("cost_colormap", "height_colormap"):
            if getattr(self, name) not in matplotlib.colormaps:
                raise InputError(
                    f"{name} must name a matplotlib colormap, got {getattr(self, name)!r}"
                )


class _Recorder:
    """Writes one run into a local recording stream; one method per kind of content."""

    def __init__(self, rec: Any, world: World, config: RecordConfig) -> None:
        import rerun as rr

        self.rr, self.rec, self.world, self.config = rr, rec, world, config
        self.vertices, self.triangles, self.normals = terrain_grid(world, config.max_terrain_side)

    def log_static(self, path: str, *entities: Any) -> None:
        self.rec.log(path, *entities, static=True)

    def terrain(self, aerial: np.ndarray | None) -> tuple[int, float]:
        """Log the terrain mesh and the north-up aerial image; return its rows and pixel (m).

        Without an aerial image, the elevation coloured by height stands in for it.
        """
        rr, v = self.rr, self.vertices
        if aerial is None:
            import matplotlib

            z = self.world.elevation[::-1]
            u = (z - z.min()) / max(float(np.ptp(z)), 1e-9)
            aerial = (matplotlib.colormaps[self.config.height_colormap](u)[..., :3] * 255).round()
            aerial = aerial.astype(np.uint8)
        aerial = np.ascontiguousarray(aerial[..., :3])
        colors = sample_image(aerial[::-1], self.world, v[..., :2].astype(np.float64))
        mesh = rr.Mesh3D(
            vertex_positions=v.reshape(-1, 3),
            triangle_indices=self.triangles,
            vertex_normals=self.normals.reshape(-1, 3),
            vertex_colors=colors.reshape(-1, 3),
        )
        self.log_static("world/terrain", mesh)
        self.log_static("maps/aerial/image", rr.Image(aerial))
        return aerial.shape[0], self.world.size_m[1] / aerial.shape[0]

    def obstacles(self) -> None:
        rr, w = self.rr, self.world
        if len(w.rock_xy):
            ground = w.height_at(w.rock_xy)
            centers = np.column_stack([w.rock_xy, ground])
            halves = np.column_stack([w.rock_radius, w.rock_radius, w.rock_height])
            rocks = rr.Ellipsoids3D(
                centers=centers, half_sizes=halves, colors=(120, 110, 100), fill_mode="solid"
            )
            self.log_static("world/rocks", rocks)
        if len(w.plant_xy):
            ground = w.height_at(w.plant_xy)
            centers = np.column_stack([w.plant_xy, ground + w.plant_height / 2])
            halves = np.column_stack([w.plant_radius, w.plant_radius, w.plant_height / 2])
            alpha = (80 + 150 * w.plant_density).astype(np.uint8)
            colors = np.column_stack([np.tile([40, 140, 50], (len(alpha), 1)), alpha])
            plants = rr.Ellipsoids3D(
                centers=centers,
                half_sizes=halves,
                colors=colors.astype(np.uint8),
                fill_mode="MajorWireframe",
            )
            self.log_static("world/vegetation", plants)

    def cost_map(self, name: str, cost: np.ndarray, cell_size: float) -> dict:
        rr, part = self.rr, entity_part(name)
        rgb, scale = cost_to_rgb(cost, self.config.cost_colormap)
        image = rr.Image(np.flipud(rgb), magnification_filter="Nearest")
        self.log_static(f"maps/{part}/image", image)
        self.log_static(f"legends/{part}", rr.Image(colorbar_image(scale, name)))
        rows, cols = map_cells(self.vertices[..., :2], cost.shape, cell_size, self.world)
        layer = self.vertices.copy()
        layer[..., 2] += self.config.cost_lift_m
        mesh = rr.Mesh3D(
            vertex_positions=layer.reshape(-1, 3),
            triangle_indices=self.triangles,
            vertex_normals=self.normals.reshape(-1, 3),
            vertex_colors=rgb[rows, cols].reshape(-1, 3),
        )
        self.log_static(f"world/cost_layers/{part}", mesh)
        return scale

    def paths(self, paths: dict[str, list[np.ndarray]], colors: dict, maps: dict) -> None:
        """3-D paths over the terrain, and 2-D paths over each map image (pixel coordinates).

        ``maps`` gives, per map entity part, the image's rows and its pixel size in metres.
        """
        rr, cfg = self.rr, self.config
        for key, strips in paths.items():
            color = colors[path_planner(key)]
            labels = [f"{key} #{i}" for i in range(len(strips))]
            lifted = [lift_path(self.world, xy, cfg.path_lift_m, cfg.path_step_m) for xy in strips]
            radius = 0.25 if key == "demo" else 0.18
            self.log_static(
                f"world/paths/{key_path(key)}",
                rr.LineStrips3D(lifted, colors=color, radii=radius, labels=labels),
            )
            for map_part, (n_rows, pixel_m) in maps.items():
                px = [
                    np.column_stack(
                        [
                            (xy[:, 0] - self.world.origin[0]) / pixel_m,
                            n_rows - (xy[:, 1] - self.world.origin[1]) / pixel_m,
                        ]
                    )
                    for xy in strips
                ]
                width = n_rows / (100.0 if key == "demo" else 150.0)  # pixels, any resolution
                strips2d = rr.LineStrips2D(px, colors=color, radii=width / 2, labels=labels)
                self.log_static(f"maps/{map_part}/paths/{key_path(key)}", strips2d)

    def rollout(self, planner: str, i: int, rollout: Any, trace: dict, color: tuple) -> None:
        rr, rec, cfg = self.rr, self.rec, self.config
        sub = f"{entity_part(planner)}/{i}"
        label = f"{planner} #{i}"
        t = trace["t"]
        if len(t):
            keep = decimate(t, cfg.pose_rate_hz)
            times = [rr.TimeColumn(TIMELINE, duration=t[keep])]
            quat_xyzw = trace["quat_wxyz"][keep][:, [1, 2, 3, 0]]
            rec.send_columns(
                f"world/rollouts/{sub}",
                indexes=times,
                columns=rr.Transform3D.columns(
                    translation=trace["pos"][keep], quaternion=quat_xyzw
                ),
            )
            half = np.array(BODY_SIZE_M) / 2
            light = tuple(int(c + 0.5 * (255 - c)) for c in color)  # stands out on its path
            body = rr.Boxes3D(half_sizes=[half], colors=light, labels=[label], fill_mode="solid")
            self.log_static(f"world/rollouts/{sub}/body", body)
            series = {
                "speed": trace["speed"][keep],
                "tilt_deg": np.degrees(trace["tilt"][keep]),
                "wheel_torque": trace["wheel_torque"][keep],
                "energy": trace["energy"][keep],
            }
            for quantity, values in series.items():
                names = [f"{label} wheel {w}" for w in range(4)] if values.ndim == 2 else [label]
                style = rr.SeriesLines(colors=[color] * len(names), names=names)
                self.log_static(f"scalars/{quantity}/{sub}", style)
                rec.send_columns(
                    f"scalars/{quantity}/{sub}",
                    indexes=times,
                    columns=rr.Scalars.columns(scalars=values),
                )
            self._trail(sub, trace, color)
        self._verdict(sub, label, rollout, t)

    def _trail(self, sub: str, trace: dict, color: tuple) -> None:
        """The driven trace up to each keyframe: strip ``k`` holds keyframes ``0 .. k``."""
        rr, t = self.rr, trace["t"]
        n_key = min(self.config.trail_keyframes, len(t))
        key_t = np.linspace(t[0], t[-1], n_key)
        pos = np.column_stack([np.interp(key_t, t, trace["pos"][:, j]) for j in range(3)])
        strips = [pos[: k + 1] for k in range(n_key)]
        self.rec.send_columns(
            f"world/driven/{sub}",
            indexes=[rr.TimeColumn(TIMELINE, duration=key_t)],
            columns=rr.LineStrips3D.columns(strips=strips),
        )
        self.log_static(f"world/driven/{sub}", rr.LineStrips3D.from_fields(colors=color, radii=0.1))

    def navigation(self, history: Mapping[str, Any], cell_size: float) -> None:
        """The map a navigating robot knew and its route, over time (:mod:`sim.navigate`).

        ``maps/navigation/image``: the priced map, unknown cells grey, north up;
        ``maps/navigation/route`` and ``world/navigation/route``: the route held from then on.
        """
        rr, cfg = self.rr, self.config
        times = np.asarray(history["t"], dtype=np.float64)
        known = np.asarray(history["known"], dtype=bool)
        cost = np.asarray(history["cost"], dtype=np.float64)
        if not (len(times) == len(known) == len(cost) == len(history["route"])):
            raise InputError("navigation: t, known, cost and route need one entry per replanning")
        rows = known.shape[1] if known.ndim == 3 else 0
        for t, k, c, route in zip(times, known, cost, history["route"], strict=True):
            rgb, _ = cost_to_rgb(c, cfg.cost_colormap)
            rgb = np.where(k[..., None], rgb, np.uint8(110)).astype(np.uint8)
            self.rec.set_time(TIMELINE, duration=float(t))
            image = rr.Image(np.flipud(rgb), magnification_filter="Nearest")
            self.rec.log("maps/navigation/image", image)
            xy = check_path("navigation", 0, route)
            px = np.column_stack(
                [
                    (xy[:, 0] - self.world.origin[0]) / cell_size,
                    rows - (xy[:, 1] - self.world.origin[1]) / cell_size,
                ]
            )
            self.rec.log("maps/navigation/route", rr.LineStrips2D([px], radii=0.15))
            lifted = lift_path(self.world, xy, cfg.path_lift_m, cfg.path_step_m)
            self.rec.log("world/navigation/route", rr.LineStrips3D([lifted], radii=0.2))

    def _verdict(self, sub: str, label: str, rollout: Any, t: np.ndarray) -> None:
        rr = self.rr
        verdict = rollout.verdict
        time_s = float(getattr(rollout, "time_s", math.nan))
        if not math.isfinite(time_s) or time_s < 0:
            time_s = float(t[-1]) if len(t) else 0.0
        level = "INFO" if verdict == "reached" else "ERROR" if verdict == "error" else "WARN"
        text = (
            f"{label}: {verdict} after {time_s:.1f} s, "
            f"{float(getattr(rollout, 'distance_m', math.nan)):.1f} m, "
            f"{float(getattr(rollout, 'energy_j', math.nan)):.0f} J"
        )
        message = str(getattr(rollout, "message", "") or "")
        if message:
            text += f": {message}"
        color = VERDICT_COLOURS.get(verdict, VERDICT_COLOURS["error"])
        self.rec.set_time(TIMELINE, duration=time_s)
        self.rec.log(f"logs/{sub}", rr.TextLog(text, level=level, color=color))
        if len(t):
            marker = rr.Points3D([[0.0, 0.0, 0.8]], radii=0.2, colors=color, labels=[verdict])
            self.rec.log(f"world/rollouts/{sub}/verdict", marker)


def default_blueprint(map_names: Sequence[str]) -> Any:
    """The layout sent with a recording: the 3-D scene large; cost maps and scalars beside it.

    The 3-D scene has one tab on the aerial terrain and one per cost map draped over it.
    """
    import rerun.blueprint as rrb

    parts = [entity_part(n) for n in map_names]
    base = ["+ /world/**", "- /world/cost_layers/**"]
    scenes = [rrb.Spatial3DView(origin="/world", contents=base, name="terrain")]
    scenes += [
        rrb.Spatial3DView(
            origin="/world", contents=[*base, f"+ /world/cost_layers/{p}/**"], name=f"cost: {n}"
        )
        for p, n in zip(parts, map_names, strict=True)
    ]
    maps = [rrb.Spatial2DView(origin="/maps/aerial", name="aerial")]
    maps += [
        rrb.Vertical(
            rrb.Spatial2DView(origin=f"/maps/{p}", name=f"cost: {n}"),
            rrb.Spatial2DView(origin=f"/legends/{p}", name="legend"),
            row_shares=[4, 1],
            name=n,
        )
        for p, n in zip(parts, map_names, strict=True)
    ]
    plots = [
        rrb.TimeSeriesView(origin=f"/scalars/{q}", name=title)
        for q, title in (
            ("speed", "speed (m/s)"),
            ("tilt_deg", "tilt (deg)"),
            ("wheel_torque", "wheel torque (N m)"),
            ("energy", "energy (J)"),
        )
    ]
    side = rrb.Vertical(
        rrb.Tabs(*maps, rrb.TextDocumentView(origin="/legend", name="legend")),
        rrb.Tabs(*plots),
        rrb.TextLogView(origin="/logs", name="verdicts"),
        row_shares=[5, 4, 2],
    )
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Tabs(*scenes), side, column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
    )


def _legend_markdown(scales: dict[str, dict], colors: dict, paths: dict, cell_size: float | None):
    def rgb(c):
        return "#{:02x}{:02x}{:02x}".format(*c)

    lines = ["# Legend", "", "## Cost maps", ""]
    if cell_size is not None:
        lines.append(f"Cells of {cell_size:g} m. Images are north up.")
    for name, s in scales.items():
        kind = "log" if s["log"] else "linear"
        lines.append(
            f"- **{name}**: {s['colormap']}, {kind} scale from {s['lo']:.4g} (dark) to "
            f"{s['hi']:.4g} (bright); impassable {rgb(IMPASSABLE_COLOR)}"
        )
    lines += ["", "## Paths and robots", ""]
    for name, c in colors.items():
        lines.append(f"- `{name}`: {rgb(c)}")
    lines += ["", "## Verdicts", ""]
    lines += [f"- {v}: {rgb(c)}" for v, c in VERDICT_COLOURS.items()]
    return "\n".join(lines) + "\n"


def record_run(
    path: str | os.PathLike,
    world: World,
    *,
    aerial: np.ndarray | None = None,
    cost_maps: Mapping[str, np.ndarray] | None = None,
    cell_size: float | None = None,
    paths: Mapping[str, Sequence[np.ndarray]] | None = None,
    rollouts: Mapping[str, Sequence[Any]] | None = None,
    app_id: str = "roughnav",
    config: RecordConfig | None = None,
    navigation: Mapping[str, Any] | None = None,
) -> Path:
    """Write a rerun recording of a run to ``path`` (atomically) and return the path.

    Parameters
    ----------
    path : path-like
        The ``.rrd`` file to write; its folder must exist.
    world : World
        The map: terrain mesh, rocks and vegetation.
    aerial : (h, w, 3) uint8, optional
        An aerial image covering the world, north up (row 0 at the northern edge), as
        :func:`learch.world.aerial.render_aerial` returns it; colours the terrain. Without it the
        terrain is coloured by height.
    cost_maps : dict of str to (R, C) float, optional
        Cost maps on the grid of ``cell_size`` metres whose south-west corner is the world's
        origin; non-finite or <= 0 costs are impassable.
    cell_size : float, optional
        Edge of a cost-map cell, metres; required when ``cost_maps`` is not empty.
    paths : dict of str to list of (K, 2) float, optional
        Polylines in map metres, e.g. ``"demo"``, ``"planned/hybrid"``. The last ``/`` part names
        the planner, which gives the colour (the same as that planner's robots).
    rollouts : dict of str to list of Rollout, optional
        Per planner name, objects with the attributes of :class:`sim.rollout.Rollout`.
    app_id : str
        The rerun application id.
    config : RecordConfig, optional
    navigation : dict, optional
        A navigation's :attr:`sim.navigate.NavResult.history` (``t``, ``known``, ``cost``,
        ``route``): the known, priced map and the route at each replanning, over time, on
        cells of ``cell_size`` (required with it).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputError
        If an argument is malformed or the folder of ``path`` cannot be written.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     out = record_run(Path(folder) / "run.rrd", World(elevation=np.zeros((8, 8))))
    ...     out.name, out.stat().st_size > 10_000
    ('run.rrd', True)
    """
    import rerun as rr

    config = config or RecordConfig()
    path = Path(path)
    cost_maps = dict(cost_maps or {})
    paths = {
        str(k): [check_path(k, i, p) for i, p in enumerate(v)] for k, v in (paths or {}).items()
    }
    rollouts = {str(k): list(v) for k, v in (rollouts or {}).items()}
    traces = {k: [check_trace(k, i, r) for i, r in enumerate(v)] for k, v in rollouts.items()}
    if cost_maps:
        if cell_size is None:
            raise InputError("cell_size (m) is required to record cost maps")
        cell_size = check_cell_size(cell_size)
    for name, cost in list(cost_maps.items()):
        if entity_part(name) == "aerial":
            raise InputError("cost_maps: the name 'aerial' is taken by the aerial image")
        cost = np.asarray(cost, dtype=np.float64)
        width, height = world.size_m
        want = (math.ceil(height / cell_size - 1e-9), math.ceil(width / cell_size - 1e-9))
        if cost.ndim != 2 or abs(cost.shape[0] - want[0]) > 1 or abs(cost.shape[1] - want[1]) > 1:
            raise InputError(
                f"cost_maps[{name!r}] has shape {cost.shape}; cells of {cell_size} m over a "
                f"{width:g} x {height:g} m world need about {want}"
            )
        cost_maps[name] = cost
    if navigation is not None:
        if cell_size is None:
            raise InputError("cell_size (m) is required to record a navigation")
        cell_size = check_cell_size(cell_size)
    if aerial is not None:
        aerial = np.asarray(aerial)
        if aerial.ndim != 3 or aerial.shape[2] not in (3, 4) or aerial.dtype != np.uint8:
            raise InputError(
                f"aerial must be an (h, w, 3) uint8 image, got {aerial.shape} {aerial.dtype}"
            )

    for what, names, to_part in (
        ("cost_maps", list(cost_maps), entity_part),
        ("paths", list(paths), key_path),
        ("rollouts", list(rollouts), entity_part),
    ):
        parts = [to_part(n) for n in names]
        clash = sorted({n for n, p in zip(names, parts, strict=True) if parts.count(p) > 1})
        if clash:
            raise InputError(f"{what}: the names {clash} map to the same entity path")
    colors = planner_colors([*(path_planner(k) for k in paths), *rollouts])
    rec = rr.RecordingStream(app_id)
    stream = rec.binary_stream()
    try:
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        rec.send_blueprint(default_blueprint(list(cost_maps)))
        recorder = _Recorder(rec, world, config)
        recorder.log_static("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP)  # x east, y north
        recorder.obstacles()
        aerial_rows, aerial_px = recorder.terrain(aerial)
        scales = {n: recorder.cost_map(n, c, cell_size) for n, c in cost_maps.items()}
        maps = {"aerial": (aerial_rows, aerial_px)}
        maps.update({entity_part(n): (c.shape[0], cell_size) for n, c in cost_maps.items()})
        recorder.paths(paths, colors, maps)
        legend = _legend_markdown(scales, colors, paths, cell_size)
        recorder.log_static("legend", rr.TextDocument(legend, media_type="text/markdown"))
        for planner, runs in rollouts.items():
            for i, (rollout, trace) in enumerate(zip(runs, traces[planner], strict=True)):
                recorder.rollout(planner, i, rollout, trace, colors[planner])
        if navigation is not None:
            recorder.navigation(navigation, cell_size)
        rec.flush()
        data = stream.read() or b""
    finally:
        rec.disconnect()
    data += stream.read() or b""
    with atomic_write(path, "wb") as handle:
        handle.write(data)
    return path
