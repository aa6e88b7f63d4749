"""Local path refinement: dodge single rocks inside the corridor, never leave it."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learch.errors import InputError
from learch.planning.paths import polyline_to_cells
from learch.terrain.vegetation import vegetation_resistance
from learch.world.world import World
from sim.local import LocalConfig, obstacle_cost, refine_path
from sim.rollout import DriveConfig, drive

N = 60  # 30 m at 0.5 m
STRAIGHT = np.array([[4.0, 15.0], [26.0, 15.0]])
FLAT = World(np.zeros((N, N)), world_id="flat")


def _rocks(xy, radius, height, base: World = FLAT) -> World:
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    k = len(xy)
    return base.replace(
        rock_xy=xy,
        rock_radius=np.broadcast_to(radius, k),
        rock_height=np.broadcast_to(height, k),
        rock_seed=np.arange(k),
    )


ROCK = _rocks([[15.0, 15.0]], 0.4, 0.4)
WALL_YS = np.arange(4.0, 26.5, 1.0)
WALL = _rocks(np.column_stack([np.full(len(WALL_YS), 15.0), WALL_YS]), 0.6, 0.8)


def _distance_to_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip((points - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.hypot(*(points - (a + t[:, None] * ab)).T)


def _min_rock_clearance(path: np.ndarray, world: World) -> float:
    """Smallest distance from the densely resampled path to a rock's edge, metres."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], int(s[-1] / 0.02) + 2)
    dense = np.column_stack([np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])])
    d = np.hypot(*(dense[:, None, :] - world.rock_xy[None]).transpose(2, 0, 1))
    return float((d - world.rock_radius[None]).min())


def test_obstacle_cost_by_hand():
    # 8 x 8 samples of 0.5 m; a 0.3 m rock of 0.4 m at (2, 2): sample (3, 3) has its centre at
    # (1.75, 1.75), 0.354 m from the rock's centre, inside the rock's inflated footprint.
    config = LocalConfig(half_width=0.3, buffer=0.5, buffer_cost=10.0)
    small = World(np.zeros((8, 8)))
    c = obstacle_cost(_rocks([[2.0, 2.0]], 0.3, 0.4, small), config)
    assert c.shape == (8, 8) and np.all(np.isfinite(c))
    assert c[3, 3] == config.obstacle_cost
    # Sample (3, 5) at (2.75, 1.75): 0.791 m from the centre, 0.491 m from the rock's edge,
    # 0.191 m into the 0.5 m soft margin that starts 0.3 m out: 10 * (1 - 0.191 / 0.5).
    clearance = math.hypot(0.75, 0.25) - 0.3
    assert c[3, 5] == pytest.approx(1.0 + 10.0 * (0.8 - clearance) / 0.5)
    assert c[0, 7] == 1.0 and c[7, 0] == 1.0  # far away: free ground
    # A rock no taller than the step height costs nothing.
    low = obstacle_cost(_rocks([[2.0, 2.0]], 0.3, 0.13, small))
    np.testing.assert_array_equal(low, 1.0)


def test_obstacle_cost_of_slopes_and_vegetation():
    x = (np.arange(N) + 0.5) * 0.5
    ramp = np.tile(math.tan(math.radians(40.0)) * np.clip(x - 15.0, 0, None), (N, 1))
    c = obstacle_cost(FLAT.replace(elevation=ramp))
    assert np.all(c[:, x > 16.0] == LocalConfig().obstacle_cost)
    assert np.all(c[:, x < 14.0] == 1.0)
    grass = obstacle_cost(FLAT.replace(grass=np.full((N, N), 0.5)), LocalConfig())
    np.testing.assert_allclose(grass, 1.0 + 0.5 * 40.0 / 100.0)  # 20 N of grass at 100 N / unit


def test_the_vegetation_limit_falls_with_the_slope_under_a_traction_angle():
    # 500 N of vegetation everywhere (a dense canopy 0.5 m tall), on level ground and on a
    # 15 deg ramp. Level: under the 700 N limit either way. On the ramp the wheels have
    # sin(35 - 15) / sin(35) of their traction left to push with: a limit of 417 N.
    x = (np.arange(N) + 0.5) * 0.5
    canopy = {
        "plant_xy": [[15.0, 15.0]],
        "plant_radius": [40.0],
        "plant_height": [0.5],
        "plant_density": [1.0],
    }
    level = FLAT.replace(**canopy)
    ramp = level.replace(elevation=np.tile(math.tan(math.radians(15.0)) * x, (N, 1)))
    np.testing.assert_allclose(vegetation_resistance(ramp)[5:-5, 5:-5], 500.0)
    traction = LocalConfig(traction_angle=math.radians(35.0))
    flat_limit = LocalConfig(traction_angle=None)
    inner = (slice(5, -5), slice(5, -5))
    assert np.all(obstacle_cost(level, traction)[inner] == 1.0 + 500.0 / 100.0)
    assert np.all(obstacle_cost(ramp, flat_limit)[inner] == 1.0 + 500.0 / 100.0)
    assert np.all(obstacle_cost(ramp, traction)[inner] == traction.obstacle_cost)
    limit = 700.0 * math.sin(math.radians(20.0)) / math.sin(math.radians(35.0))
    assert 416.0 < limit < 418.0


def test_a_bush_that_stalls_the_robot_is_dodged():
    # A dense bush 1.2 m tall of radius 1 m: 1200 N at its centre, past the 700 N stall limit.
    bush = FLAT.replace(
        plant_xy=[[15.0, 15.0]], plant_radius=[1.0], plant_height=[1.2], plant_density=[1.0]
    )
    config = LocalConfig()
    c = obstacle_cost(bush, config)
    assert c[30, 30] == config.obstacle_cost  # the sample at (15.25, 15.25)
    refined = refine_path(bush, STRAIGHT, config)
    resistance = vegetation_resistance(bush)
    cells = polyline_to_cells(refined, 0.5, (0.0, 0.0))
    assert resistance[cells[:, 0], cells[:, 1]].max() < config.vegetation_limit
    assert drive(bush, STRAIGHT).verdict == "reached"
    assert drive(bush, STRAIGHT, DriveConfig(local=None)).verdict == "stuck"


def test_straight_path_on_free_ground_is_unchanged():
    np.testing.assert_array_equal(refine_path(FLAT, STRAIGHT), STRAIGHT)
    # Hazards off the path do not change it either.
    off = _rocks([[15.0, 25.0]], 0.5, 0.5)
    np.testing.assert_array_equal(refine_path(off, STRAIGHT), STRAIGHT)


def test_a_single_tall_rock_is_dodged_inside_the_corridor():
    config = LocalConfig()
    refined = refine_path(ROCK, STRAIGHT, config)
    np.testing.assert_array_equal(refined[0], STRAIGHT[0])
    np.testing.assert_array_equal(refined[-1], STRAIGHT[-1])
    # The robot's half-width plus some of the soft margin stays between the path and the rock.
    assert _min_rock_clearance(refined, ROCK) > config.half_width
    offset = _distance_to_segment(refined, *STRAIGHT)
    assert offset.max() <= config.corridor
    assert 0.5 < offset.max() < 2.0  # a small dodge, not a detour
    # Away from the rock it runs on the global path itself.
    far = np.abs(refined[:, 0] - 15.0) > 4.0
    np.testing.assert_allclose(offset[far], 0.0, atol=1e-12)


def test_a_wall_across_the_corridor_is_crossed_not_bypassed():
    config = LocalConfig()
    refined = refine_path(WALL, STRAIGHT, config)
    # No way round inside the corridor: the path stays in it and crosses the wall.
    assert _distance_to_segment(refined, *STRAIGHT).max() <= config.corridor
    assert refined[:, 0].min() < 15.0 < refined[:, 0].max()
    assert _min_rock_clearance(refined, WALL) < 0.0
    # A corridor wide enough to go round an end of the wall (y = 3.4 or 26.6) would be used.
    wide = refine_path(WALL, STRAIGHT, LocalConfig(corridor=13.0))
    assert _min_rock_clearance(wide, WALL) > config.half_width


def test_driving_past_a_single_rock_is_reached_only_with_refinement():
    with_local = drive(ROCK, STRAIGHT)
    without = drive(ROCK, STRAIGHT, DriveConfig(local=None))
    assert with_local.verdict == "reached", with_local.message
    assert without.verdict == "stuck", without.message
    # Stopped at the rock: its front bumper (0.5 m ahead of the centre) against the rock.
    stop_x = without.trace["pos"][-1, 0]
    assert 15.0 - 0.4 - 0.8 < stop_x < 15.0 - 0.4
    # With refinement the chassis never came near the rock.
    pos = with_local.trace["pos"]
    assert np.hypot(pos[:, 0] - 15.0, pos[:, 1] - 15.0).min() > 0.4 + 0.2


def test_a_wall_still_stops_the_robot_with_refinement():
    r = drive(WALL, STRAIGHT)
    assert r.verdict == "stuck", r.message
    assert r.trace["pos"][:, 0].max() < 15.0


@settings(max_examples=25, deadline=None)
@given(
    x=st.floats(8.0, 22.0),
    y=st.floats(12.0, 18.0),
    radius=st.floats(0.1, 1.2),
    height=st.floats(0.05, 1.0),
)
def test_refinement_keeps_the_ends_and_the_corridor_and_is_deterministic(x, y, radius, height):
    world = _rocks([[x, y]], radius, height)
    config = LocalConfig()
    refined = refine_path(world, STRAIGHT, config)
    np.testing.assert_array_equal(refine_path(world, STRAIGHT, config), refined)
    np.testing.assert_array_equal(refined[[0, -1]], STRAIGHT)
    assert refined.dtype == np.float64 and refined.ndim == 2 and refined.shape[1] == 2
    assert _distance_to_segment(refined, *STRAIGHT).max() <= config.corridor + 1e-9
    assert np.all(np.hypot(*np.diff(refined, axis=0).T) > 0)  # no repeated vertex
    if height <= config.step_height:
        np.testing.assert_array_equal(refined, STRAIGHT)
    elif abs(y - 15.0) < 3.0 - radius - 1.2:
        # Room to pass on the far side: the path keeps the robot's half-width off the rock.
        assert _min_rock_clearance(refined, world) > config.half_width


def test_bad_inputs_are_rejected():
    with pytest.raises(InputError, match=r"LocalConfig\.corridor"):
        LocalConfig(corridor=0.0)
    with pytest.raises(InputError, match=r"LocalConfig\.max_slope"):
        LocalConfig(max_slope=2.0)
    for angle in (0.0, -0.1, math.pi / 2, math.nan, "35", True):
        with pytest.raises(InputError, match=r"LocalConfig\.traction_angle"):
            LocalConfig(traction_angle=angle)
    with pytest.raises(InputError, match=r"DriveConfig\.local"):
        DriveConfig(local=3.0)
    with pytest.raises(InputError, match="outside"):
        refine_path(ROCK, [[4.0, 15.0], [40.0, 15.0]])
    with pytest.raises(InputError, match="cost has shape"):
        refine_path(ROCK, STRAIGHT, cost=np.ones((3, 3)))
    with pytest.raises(InputError, match="LocalConfig"):
        refine_path(ROCK, STRAIGHT, config=DriveConfig())


def test_simulate_cli_refines_unless_told_not_to(tmp_path):
    from learch.world.world import save_world
    from sim.cli import main

    save_world(ROCK, tmp_path / "w.npz")
    line = {"type": "LineString", "coordinates": STRAIGHT.tolist()}
    feature = {"type": "Feature", "properties": {}, "geometry": line}
    (tmp_path / "p.geojson").write_text(
        json.dumps({"type": "FeatureCollection", "features": [feature]})
    )
    argv = ["simulate", "--world", str(tmp_path / "w.npz"), "--path", str(tmp_path / "p.geojson")]
    verdicts = {}
    for flags in ([], ["--no-local"]):
        out = tmp_path / ("run" + "".join(flags))
        assert main([*argv, "--out", str(out), *flags]) == 0
        summary = json.loads((out / "simulate.json").read_text())
        verdicts[bool(flags)] = summary["verdicts"]
        assert (summary["config"]["local"] is None) == bool(flags)
    assert verdicts == {False: {"reached": 1}, True: {"stuck": 1}}
