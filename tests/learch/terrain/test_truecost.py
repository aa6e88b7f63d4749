import math
from types import SimpleNamespace

import numpy as np
import pytest

from learch.errors import InputError
from learch.names import TRUTHS
from learch.terrain.cells import cell_stats
from learch.terrain.truecost import TrueCostConfig, cost_from_stats, true_cost
from learch.world.world import World

HANDSET = "handset"


def _tilted(deg, shape=(32, 32), res=0.5):
    y = (np.arange(shape[0]) + 0.5) * res
    return World(elevation=np.repeat(np.tan(np.radians(deg)) * y[:, None], shape[1], axis=1))


def _stats(**fields):
    base = {k: np.zeros((1, 3)) for k in ("slope", "rock_height_max", "rock_cover")}
    base |= {"veg_density": np.zeros((1, 3)), "veg_height": np.zeros((1, 3))}
    base |= {k: np.asarray(v, dtype=float) for k, v in fields.items()}
    return SimpleNamespace(**base)


def test_flat_open_ground_costs_one():
    for truth in TRUTHS:
        cost = true_cost(World(elevation=np.zeros((40, 24))), 4.0, truth)
        assert cost.shape == (5, 3) and np.all(cost == 1.0)


def test_handset_slope_term_and_limit():
    cfg = TrueCostConfig()
    cost = true_cost(_tilted(20.0), 4.0, HANDSET)
    np.testing.assert_allclose(cost, 1.0 + cfg.slope_weight * (20.0 / 30.0) ** 2, rtol=1e-9)
    assert np.all(np.isinf(true_cost(_tilted(31.0), 4.0, HANDSET)))
    steeper = true_cost(_tilted(31.0), 4.0, TrueCostConfig(max_slope=math.radians(35)))
    np.testing.assert_allclose(steeper, 1.0 + 4.0 * (31.0 / 35.0) ** 2, rtol=1e-9)


def test_handset_formula_by_hand():
    stats = _stats(
        slope=[[0.0, math.radians(15), 0.0]],
        rock_height_max=[[0.25, 0.0, 1.5]],
        rock_cover=[[0.5, 0.0, 0.2]],
        veg_density=[[0.0, 0.5, 1.0]],
        veg_height=[[0.0, 10.0, 0.5]],
    )
    cost = cost_from_stats(stats)
    # cell 0: rubble 4 * 0.5 * (0.25 / 0.5); cell 1: slope 4 * 0.25 + vegetation 3 * 0.5 * cap 3
    assert cost[0, 0] == pytest.approx(1.0 + 1.0)
    assert cost[0, 1] == pytest.approx(1.0 + 1.0 + 4.5)
    assert cost[0, 2] == np.inf  # a rock of 1.5 m is too tall to pass
    loose = cost_from_stats(stats, TrueCostConfig(max_rock_height=2.0))
    assert loose[0, 2] == pytest.approx(1.0 + 4.0 * 0.2 * 2.0 + 3.0 * 1.0 * 0.5)


def test_handset_rocks_and_vegetation_raise_cost_locally():
    flat = np.zeros((32, 32))
    low = World(
        elevation=flat, rock_xy=[[2.0, 2.0]], rock_radius=[1.0], rock_height=[0.4], rock_seed=[7]
    )
    tall = low.replace(rock_height=[1.1])
    cost = true_cost(low, 4.0, HANDSET)
    stats = cell_stats(low, 4.0)
    assert cost[0, 0] == pytest.approx(1.0 + 4.0 * stats.rock_cover[0, 0] * 0.8)
    assert cost[0, 0] > 1.0 and np.all(cost.ravel()[1:] == 1.0)
    assert np.isinf(true_cost(tall, 4.0, HANDSET)[0, 0])

    def veg(density):
        return World(
            elevation=flat,
            plant_xy=[[10.0, 10.0]],
            plant_radius=[2.0],
            plant_height=[1.5],
            plant_density=[density],
        )

    sparse, dense = true_cost(veg(0.3), 4.0, HANDSET), true_cost(veg(0.9), 4.0, HANDSET)
    assert np.all(dense >= sparse) and dense.max() > sparse.max() > 1.0
    assert np.all(np.isfinite(dense))


def test_handset_passable_costs_are_bounded():
    rng = np.random.default_rng(0)
    stats = _stats(
        slope=rng.uniform(0, 0.6, (1, 3)),
        rock_height_max=rng.uniform(0, 1.2, (1, 3)),
        rock_cover=rng.uniform(0, 1, (1, 3)),
        veg_density=rng.uniform(0, 1, (1, 3)),
        veg_height=rng.uniform(0, 8, (1, 3)),
    )
    cost = cost_from_stats(stats)
    finite = cost[np.isfinite(cost)]
    assert np.all(finite >= 1.0) and np.all(finite <= TrueCostConfig().max_cost)


@pytest.mark.parametrize(
    ("field", "value"),
    [("max_slope", 0.0), ("max_slope", 2.0), ("slope_weight", -1.0), ("veg_height_ref", 0.0)],
)
def test_config_validation(field, value):
    with pytest.raises(InputError, match=field):
        TrueCostConfig(**{field: value})
