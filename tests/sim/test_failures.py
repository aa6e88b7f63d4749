"""Failed rollouts are classed by the hazard where they ended, against the calibrated limits."""

import numpy as np
import pytest

from learch.world.world import World
from sim.failures import explain_failure, explain_failures
from sim.outcomes import FAILURE_CLASSES
from sim.report import failure_lines
from sim.rollout import Rollout


def _ended_at(x, y, verdict="stuck", time_s=12.0) -> Rollout:
    pos = np.array([[x - 3.0, y, 0.0], [x, y, 0.0]])
    return Rollout(verdict, time_s, 3.0, 50.0, "", {"pos": pos})


def _world(**fields) -> World:
    return World(np.zeros((40, 40)), resolution=0.5, **fields)


def test_each_hazard_is_named_where_the_rollout_ended():
    bush = _world(
        plant_xy=[[15.0, 15.0]], plant_radius=[2.0], plant_height=[1.2], plant_density=[0.9]
    )
    assert explain_failure(bush, _ended_at(15.0, 15.0))["class"] == "vegetation"
    assert explain_failure(bush, _ended_at(5.0, 5.0))["class"] == "control"
    rock = _world(rock_xy=[[10.0, 10.0]], rock_radius=[0.5], rock_height=[0.6], rock_seed=[1])
    found = explain_failure(rock, _ended_at(10.5, 10.0))
    assert found["class"] == "rock" and "0.6" in found["detail"]
    y = (np.arange(40) + 0.5) * 0.5
    steep = World(np.repeat(np.where(y > 10, (y - 10) * 1.2, 0.0)[:, None], 40, axis=1))
    assert explain_failure(steep, _ended_at(10.0, 12.0, "flipped"))["class"] == "slope"
    assert explain_failure(steep, _ended_at(10.0, 12.0, "flipped", 0.5))["class"] == "start"


def test_every_failed_rollout_of_every_planner_is_explained():
    world = _world()

    class Demo:
        world_id = world.world_id

    driven = {
        "expert": [(0, _ended_at(5.0, 5.0)), (1, _ended_at(5.0, 5.0, "reached"))],
        "hybrid": [(0, _ended_at(6.0, 6.0, "flipped"))],
    }
    found = explain_failures([world], [Demo(), Demo()], driven)
    assert [f["demo"] for f in found["expert"]] == [0]
    assert [f["class"] for f in found["hybrid"]] == ["control"]
    assert all(f["class"] in FAILURE_CLASSES for rows in found.values() for f in rows)
    lines = "\n".join(failure_lines({"failures": found}))
    assert "| expert | 1 |" in lines and "demo 0 on" in lines


@pytest.mark.parametrize("metrics", [{}, {"failures": {}}])
def test_a_run_without_failure_analysis_says_so(metrics):
    assert failure_lines(metrics) == ["No failure analysis in this run."]
