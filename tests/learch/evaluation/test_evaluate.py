"""evaluate_model on tiny worlds (the true cost reproduces the expert exactly), no-path
accounting, the per-demonstration table, bad inputs, and the figures it writes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from learch.demonstrations.expert import generate_demos
from learch.demonstrations.tracks import Demo
from learch.errors import InputError
from learch.evaluation.evaluate import aligned_table, evaluate_model, write_evaluation_figures
from learch.evaluation.metrics import METRICS
from learch.learning.costmodel import CostModel
from learch.learning.maxent import path_nll
from learch.learning.regressors import LinearRegressor
from learch.learning.train import FeatureMap, TrainConfig, train
from learch.planning.paths import polyline_to_cells
from learch.terrain.features import Normalizer
from learch.terrain.truecost import true_cost
from learch.world.generate import generate_world

H = 4.0
N_BOOT = 50
PNG = b"\x89PNG\r\n\x1a\n"


class TrueCost:
    """Baseline: the expert's own hidden cost (as in tools/reproduce_paper.py)."""

    def __init__(self, cell_size: float) -> None:
        self.cell_size = cell_size

    def world_cost(self, world) -> np.ndarray:
        return true_cost(world, self.cell_size)


class ConstantCost:
    """Baseline: cost 1 everywhere, so the planner returns a shortest path."""

    def __init__(self, cell_size: float) -> None:
        self.cell_size = cell_size

    def world_cost(self, world) -> np.ndarray:
        return np.ones_like(true_cost(world, self.cell_size))


class WallCost(ConstantCost):
    """Cost 1 with an impassable column ``col``: nothing crosses it."""

    def __init__(self, cell_size: float, col: int) -> None:
        super().__init__(cell_size)
        self.col = col

    def world_cost(self, world) -> np.ndarray:
        cost = super().world_cost(world)
        cost[:, self.col] = np.inf
        return cost


@pytest.fixture(scope="module")
def held_out():
    """Two 48 m worlds (12 × 12 cells of 4 m) with 4 noise-free expert demonstrations each."""
    worlds = [generate_world(seed, size_m=48.0, kind="mixed") for seed in (1, 2)]
    demos = []
    for k, world in enumerate(worlds):
        demos += generate_demos(world, 4, seed=10 + k, cell_size=H, min_separation_m=20.0)
    return worlds, demos


@pytest.fixture(scope="module")
def true_eval(held_out):
    worlds, demos = held_out
    return evaluate_model(TrueCost(H), worlds, demos, n_boot=N_BOOT, workers=1)


# ------------------------------------------------------------------------------ evaluate_model


def test_the_true_cost_reproduces_every_demonstration_exactly(held_out, true_eval):
    worlds, demos = held_out
    ev, n = true_eval, len(demos)
    assert ev.no_path == 0 and ev.metrics["no_path"] == 0 and ev.metrics["n"] == n
    table = ev.metrics["per_trajectory"]
    assert table["precision"] == [1.0] * n
    assert table["precision_within_one"] == [1.0] * n
    assert table["mismatch"] == [0] * n
    assert table["relative_mismatch"] == [0.0] * n
    assert table["modified_hausdorff_m"] == [0.0] * n
    assert table["cost_ratio"] == [1.0] * n
    for m in ("precision", "cost_ratio"):
        assert ev.metrics["summary"][m] == {"median": 1.0, "ci95": [1.0, 1.0], "mean": 1.0, "n": n}
    for planned, example in zip(ev.planned, ev.examples, strict=True):
        np.testing.assert_array_equal(planned, example)
    # examples are the rasterised tracks; maps are keyed by world id
    for demo, example in zip(demos, ev.examples, strict=True):
        world = next(w for w in worlds if w.world_id == demo.world_id)
        np.testing.assert_array_equal(example, polyline_to_cells(demo.xy, H, world.origin))
        assert example.dtype == np.int64 and example.shape[1] == 2
        assert tuple(example[0]) == demo.start and tuple(example[-1]) == demo.goal
    assert sorted(ev.cost_maps) == sorted(ev.true_costs) == sorted(w.world_id for w in worlds)
    for world in worlds:
        truth = true_cost(world, H)
        np.testing.assert_array_equal(ev.true_costs[world.world_id], truth)
        np.testing.assert_array_equal(ev.cost_maps[world.world_id], truth)


def test_per_trajectory_lists_line_up_with_the_demonstrations(held_out, true_eval):
    _, demos = held_out
    table = true_eval.metrics["per_trajectory"]
    assert set(table) == {*METRICS, "nll", "world_id", "demo_index"}
    assert all(len(v) == len(demos) for v in table.values())
    assert table["demo_index"] == list(range(len(demos)))
    assert table["world_id"] == [d.world_id for d in demos]


def test_a_shortest_path_never_beats_the_optimal_examples(held_out):
    worlds, demos = held_out
    ev = evaluate_model(ConstantCost(H), worlds, demos, n_boot=N_BOOT, workers=1)
    table = ev.metrics["per_trajectory"]
    assert ev.no_path == 0 and len(table["cost_ratio"]) == len(demos)
    # None: the straight path crosses an impassable cell of the true cost (ratio inf)
    assert all(r is None or r >= 1.0 - 1e-12 for r in table["cost_ratio"])
    assert all(0.0 <= p <= 1.0 for p in table["precision"])
    assert min(table["precision"]) < 1.0  # the terrain matters on these worlds
    for planned, example in zip(ev.planned, ev.examples, strict=True):
        assert (planned[0] == example[0]).all() and (planned[-1] == example[-1]).all()
    # the same seed gives the same table, bootstrap intervals included
    again = evaluate_model(ConstantCost(H), worlds, demos, n_boot=N_BOOT, workers=2)
    assert again.metrics == ev.metrics


class ScaledTrueCost(TrueCost):
    """The true cost times ``scale``: the same optimal paths, a sharper MaxEnt distribution."""

    def __init__(self, cell_size: float, scale: float) -> None:
        super().__init__(cell_size)
        self.scale = scale

    def world_cost(self, world) -> np.ndarray:
        return self.scale * super().world_cost(world)


def test_the_nll_of_each_demonstration_is_that_of_its_example_under_the_cost_map(
    held_out, true_eval
):
    worlds, demos = held_out
    table, summary = true_eval.metrics["per_trajectory"], true_eval.metrics["summary"]
    by_id = {w.world_id: w for w in worlds}
    for i, demo in enumerate(demos):
        cost = true_cost(by_id[demo.world_id], H)
        assert table["nll"][i] == pytest.approx(path_nll(cost, [true_eval.examples[i]], H)[0])
    assert all(v > 0 for v in table["nll"]) and summary["nll"]["n"] == len(demos)
    # the examples are optima of the true cost: scaling it up concentrates the distribution on
    # them, so every NLL falls (d NLL(tC)/dt = cost(example) - E_t[cost] <= 0)
    sharp = evaluate_model(ScaledTrueCost(H, 5.0), worlds, demos, n_boot=N_BOOT, workers=1)
    assert all(
        a < b for a, b in zip(sharp.metrics["per_trajectory"]["nll"], table["nll"], strict=True)
    )
    plain = evaluate_model(TrueCost(H), worlds, demos, n_boot=N_BOOT, workers=1, nll=False)
    assert "nll" not in plain.metrics["per_trajectory"] and "nll" not in plain.metrics["summary"]


@pytest.fixture(scope="module")
def flat():
    return generate_world(3, size_m=48.0, kind="flat")  # finite true cost everywhere


def test_demonstrations_without_a_path_are_counted_and_left_out(flat):
    wid = flat.world_id
    demos = [
        Demo(wid, [[2.0, 2.0], [46.0, 2.0]]),  # cols 0 -> 11: crosses the wall at col 6
        Demo(wid, [[2.0, 2.0], [18.0, 30.0]]),  # cols 0 -> 4
        Demo(wid, [[22.0, 46.0], [30.0, 2.0]]),  # cols 5 -> 7: crosses it
        Demo(wid, [[30.0, 2.0], [46.0, 46.0]]),  # cols 7 -> 11
    ]
    ev = evaluate_model(WallCost(H, col=6), [flat], demos, n_boot=N_BOOT, workers=1)
    assert ev.no_path == ev.metrics["no_path"] == 2
    assert [p is None for p in ev.planned] == [True, False, True, False]
    assert all(e is not None for e in ev.examples)  # every demo still gets its example path
    assert ev.metrics["n"] == 2
    table = ev.metrics["per_trajectory"]
    assert table["demo_index"] == [1, 3] and table["world_id"] == [wid, wid]
    assert all(len(v) == 2 for v in table.values())
    assert all(s["n"] == 2 for s in ev.metrics["summary"].values())
    for i in (1, 3):
        assert (ev.planned[i][:, 1] != 6).all()
    # straight lines on a flat world are optimal, and the planner finds one as cheap
    assert all(math.isclose(r, 1.0, rel_tol=1e-3) for r in table["cost_ratio"])
    aligned = aligned_table(ev, len(demos))
    assert aligned["planned"] == [False, True, False, True]
    assert aligned["precision"][0] is None and aligned["precision"][2] is None
    assert aligned["precision"][1] == table["precision"][0]
    assert aligned["world_id"] == [None, wid, None, wid]
    assert "demo_index" not in aligned
    assert all(len(v) == len(demos) for v in aligned.values())


def test_no_path_for_any_demonstration_gives_empty_metrics(flat):
    demos = [Demo(flat.world_id, [[2.0, 2.0], [46.0, 2.0]])]
    ev = evaluate_model(WallCost(H, col=6), [flat], demos, n_boot=N_BOOT, workers=1)
    assert ev.no_path == 1 and ev.planned == [None] and ev.metrics["n"] == 0
    assert ev.metrics["per_trajectory"]["demo_index"] == []
    assert ev.metrics["summary"]["precision"]["n"] == 0
    assert ev.metrics["summary"]["precision"]["median"] is None


def test_worlds_without_demonstrations_are_skipped(held_out):
    worlds, demos = held_out
    first = [d for d in demos if d.world_id == worlds[0].world_id]
    ev = evaluate_model(TrueCost(H), worlds, first, n_boot=N_BOOT, workers=1)
    assert list(ev.cost_maps) == list(ev.true_costs) == [worlds[0].world_id]
    assert ev.metrics["per_trajectory"]["demo_index"] == list(range(len(first)))


def test_bad_inputs_are_input_errors(held_out):
    worlds, demos = held_out
    with pytest.raises(InputError, match="given twice"):
        evaluate_model(TrueCost(H), [worlds[0], worlds[0]], demos[:1])
    with pytest.raises(InputError, match="no demonstrations"):
        evaluate_model(TrueCost(H), worlds, [])
    stray = Demo("elsewhere", demos[0].xy)
    with pytest.raises(InputError, match=r"demos\[1\] belongs to world 'elsewhere'"):
        evaluate_model(TrueCost(H), worlds, [demos[0], stray])
    off = Demo(worlds[0].world_id, [[2.0, 2.0], [500.0, 2.0]])
    with pytest.raises(InputError, match=rf"demos\[1\] on world '{worlds[0].world_id}'"):
        evaluate_model(TrueCost(H), worlds, [demos[0], off])
    with pytest.raises(InputError, match=r"model\.cell_size"):
        evaluate_model(TrueCost(0.0), worlds, demos)


# ---------------------------------------------------------------------------------- figures


@pytest.fixture(scope="module")
def trained(held_out):
    """A hybrid and a geometric model, two LEARCH iterations each on two training worlds."""
    worlds = [generate_world(seed, size_m=48.0, kind="mixed") for seed in (5, 6)]
    demos = []
    for k, world in enumerate(worlds):
        demos += generate_demos(world, 4, seed=k, cell_size=H, min_separation_m=20.0)
    models = {}
    for space in ("hybrid", "geometric"):
        maps = [FeatureMap.from_world(w, space, H) for w in worlds]
        cfg = TrainConfig(features=space, regressor="linear", iterations=2, patience=50)
        models[space] = train(maps, demos, cfg)
        assert models[space].history
    test_worlds, test_demos = held_out
    evaluations = {
        name: evaluate_model(m, test_worlds, test_demos, n_boot=N_BOOT, workers=1)
        for name, m in models.items()
    }
    return models, evaluations


def _pngs(folder):
    names = sorted(p.name for p in folder.iterdir())
    for name in names:
        assert (folder / name).read_bytes()[:8] == PNG, name
    return names


def test_figures_of_a_hybrid_and_a_geometric_model(held_out, trained, tmp_path):
    worlds, demos = held_out
    models, evaluations = trained
    names = list(models)
    written = write_evaluation_figures(
        tmp_path, names, [models[n] for n in names], worlds, demos, evaluations
    )
    assert written == [
        "fig1_cost_maps.png", "fig2_cost_difference.png", "fig3_precision.png",
        "training_curves.png",
    ]  # fmt: skip
    assert _pngs(tmp_path) == sorted(written)


def test_one_untrained_model_gets_no_difference_map_nor_training_curves(held_out, tmp_path):
    worlds, demos = held_out
    lin = LinearRegressor(3)
    lin.weight[:] = [1.0, 2.0, 3.0]
    model = CostModel("hybrid", Normalizer((0.0,) * 3, (1.0,) * 3), "exponentiated", 1.0,
                      [0.5], [lin], H)  # fmt: skip
    assert model.history == []
    ev = evaluate_model(model, worlds, demos, n_boot=N_BOOT, workers=1)
    assert ev.no_path == 0
    written = write_evaluation_figures(tmp_path, ["hand"], [model], worlds, demos, {"hand": ev})
    assert written == ["fig1_cost_maps.png", "fig3_precision.png"]
    assert _pngs(tmp_path) == written


def test_impassable_paths_count_every_non_finite_cost_ratio():
    from learch.evaluation.evaluate import ModelEvaluation
    from learch.evaluation.metrics import wilson_interval

    ev = ModelEvaluation(
        {"per_trajectory": {"cost_ratio": [1.0, float("inf"), None, 1.2]}}, [], [], {}, {}
    )
    assert ev.impassable_paths() == {
        "count": 2,
        "n": 4,
        "share": 0.5,
        "ci95": wilson_interval(2, 4),
    }


def test_the_nll_is_left_out_above_its_grid_limit(held_out, monkeypatch):
    import learch.evaluation.evaluate as evaluate

    worlds, demos = held_out
    monkeypatch.setattr(evaluate, "NLL_MAX_CELLS", 143)  # the 12 x 12 grids have 144 cells
    ev = evaluate.evaluate_model(TrueCost(H), worlds, demos, n_boot=N_BOOT, workers=1)
    assert "nll" not in ev.metrics["per_trajectory"] and ev.metrics["n"] == len(demos)
