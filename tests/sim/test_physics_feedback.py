"""MuJoCo drives of physics feedback: each on a crop of its world, with the physics of the map."""

from __future__ import annotations

import numpy as np
import pytest

from learch.errors import InputError
from learch.learning.feedback import Stretch
from learch.world.generate import generate_world
from learch.world.world import World
from sim.feedback import physics_drive, stretch_job
from sim.rollout import drive

H = 4.0


@pytest.fixture(scope="module")
def world() -> World:
    return generate_world(3, size_m=80.0, kind="mixed")


def test_a_crop_keeps_the_ground_and_everything_that_reaches_into_it(world):
    crop = world.crop(20.3, 30.0, 45.0, 52.2)
    x0, y0, x1, y1 = crop.bounds
    assert (x0, y0) == (20.0, 30.0) and (x1, y1) == (45.0, 52.5)
    r0, c0 = 60, 40
    assert np.array_equal(crop.elevation, world.elevation[r0 : r0 + crop.shape[0], c0:90])
    for xy, radius, kept in (
        (world.rock_xy, world.rock_radius, crop.rock_xy),
        (world.plant_xy, world.plant_radius, crop.plant_xy),
    ):
        gap = np.hypot(*(xy - np.clip(xy, [x0, y0], [x1, y1])).T)
        assert {tuple(p) for p in xy[gap <= radius]} == {tuple(p) for p in kept}
    with pytest.raises(InputError, match="fewer than 2 x 2"):
        world.crop(200.0, 200.0, 210.0, 210.0)
    with pytest.raises(InputError, match="xmin < xmax"):
        world.crop(5.0, 0.0, 1.0, 3.0)


@pytest.mark.parametrize(
    "cells",
    [
        [[4, 3], [4, 4], [5, 5], [6, 6], [6, 7]],
        [[12, 4], [11, 5], [10, 6], [9, 7], [8, 8], [7, 9], [6, 10]],
        [[2, 8], [3, 8], [4, 8], [5, 8], [6, 8], [7, 8]],
    ],
)
def test_a_stretch_drives_on_its_crop_as_on_the_whole_map(world, cells):
    stretch = Stretch(world.world_id, 0, np.array(cells))
    crop, xy = stretch_job(world, stretch, H)
    assert crop.size_m[0] < world.size_m[0]
    whole, cropped = drive(world, xy), drive(crop, xy)
    assert cropped.verdict == whole.verdict
    end = np.hypot(*(cropped.trace["pos"][-1, :2] - whole.trace["pos"][-1, :2]))
    assert end < 0.25, (whole.verdict, end)


def test_physics_drive_gives_one_outcome_per_stretch_in_order(world):
    stretches = [
        Stretch(world.world_id, 0, np.array([[4, 3], [4, 4], [4, 5]])),
        Stretch(world.world_id, 1, np.array([[9, 9], [10, 10]])),
    ]
    outcomes = physics_drive([world], H)(stretches)
    assert len(outcomes) == 2
    for s, o in zip(stretches, outcomes, strict=True):
        again = drive(*stretch_job(world, s, H)[:1], stretch_job(world, s, H)[1])
        assert o.verdict == again.verdict
        assert np.allclose(o.end_xy, again.trace["pos"][-1, :2])
    with pytest.raises(InputError, match="not among"):
        physics_drive([world], H)([Stretch("elsewhere", 0, np.array([[1, 1], [2, 2]]))])
