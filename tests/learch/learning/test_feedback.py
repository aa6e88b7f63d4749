"""Physics feedback in LEARCH: which stretches are driven, the negatives of failed drives, and
that failures teach the cost what the demonstrations could not (docs/formulation.md §6)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from learch.demonstrations.tracks import Demo
from learch.errors import FormatError, InputError
from learch.grid import cells_to_xy
from learch.learning.checkpoint import read_checkpoint
from learch.learning.feedback import (
    DriveOutcome,
    Stretch,
    check_negatives,
    choose_stretches,
    negatives_of,
    off_corridor_runs,
    pieces,
)
from learch.learning.regressors import MLPConfig
from learch.learning.train import FeatureMap, TrainConfig, train
from learch.planning.paths import cells_to_polyline
from learch.planning.planner import plan_many

H = 4.0


def _row(*cols, r=0):
    return np.array([[r, c] for c in cols])


def test_runs_off_the_corridor_are_extended_onto_it():
    example = _row(*range(8))
    plan = np.array([[0, 0], [1, 1], [2, 2], [2, 3], [1, 4], [0, 5], [1, 6], [0, 7]])
    # (1, 6) is within one cell of the example: no second run
    assert [r.tolist() for r in off_corridor_runs(plan, example)] == [
        [[1, 1], [2, 2], [2, 3], [1, 4]]
    ]
    two = np.array([[0, 0], [2, 1], [0, 2], [0, 3], [3, 4], [0, 5]])
    runs = off_corridor_runs(two, example)
    assert [r.tolist() for r in runs] == [[[0, 0], [2, 1], [0, 2]], [[0, 3], [3, 4], [0, 5]]]
    # a run at the very start has no cell before it to extend onto
    assert off_corridor_runs(np.array([[3, 0], [0, 1]]), example)[0].tolist() == [[3, 0], [0, 1]]


def test_pieces_cover_the_run_and_share_their_ends():
    run = _row(*range(10))
    for n in (2, 3, 4, 10, 12):
        cut = pieces(run, n)
        assert all(2 <= len(p) <= n for p in cut)
        assert all((a[-1] == b[0]).all() for a, b in itertools.pairwise(cut))
        joined = np.concatenate([cut[0]] + [p[1:] for p in cut[1:]])
        assert joined.tolist() == run.tolist()


def test_choice_is_round_robin_seeded_and_skips_what_was_driven():
    cands = [
        [Stretch("w", d, _row(k, k + 1, r=d)) for k in range(n)] for d, n in enumerate((3, 1, 2))
    ]
    first = choose_stretches(cands, 3, (0, 1), set())
    assert sorted(s.demo for s in first) == [0, 1, 2]  # one of each before any second one
    assert [s.key() for s in first] == [s.key() for s in choose_stretches(cands, 3, (0, 1), set())]
    everything = choose_stretches(cands, 100, (0, 1), set())
    assert len(everything) == 6 and len({s.key() for s in everything}) == 6
    rest = choose_stretches(cands, 100, (0, 2), {s.key() for s in first})
    assert {s.key() for s in rest} == {s.key() for s in everything} - {s.key() for s in first}


def test_a_failed_drive_gives_the_cells_before_it_within_the_radius():
    stretch = Stretch("w", 3, _row(*range(6)))
    end = tuple(cells_to_xy(np.array([0, 3]), H) + np.array([1.0, 0.0]))  # past cell 3's centre
    rec = negatives_of(stretch, DriveOutcome("flipped", end), (4, 8), H, (0.0, 0.0), 6.0)
    assert rec["cells"] == [[0, 2], [0, 3]]  # cell 4 lies beyond the failure, cell 1 too far
    assert rec["u"] == [4.0, 4.0]  # each inner cell is visited by two half-steps of 2 m
    assert rec["world"] == "w" and rec["demo"] == 3 and rec["verdict"] == "flipped"
    assert check_negatives([rec], "here") == [rec]
    tiny = negatives_of(stretch, DriveOutcome("stuck", end), (4, 8), H, (0.0, 0.0), 0.1)
    assert tiny["cells"] == [[0, 3]]  # at least the nearest cell
    for verdict in ("reached", "error"):
        assert negatives_of(stretch, DriveOutcome(verdict, end), (4, 8), H, (0, 0), 6.0) is None
    assert negatives_of(stretch, DriveOutcome("stuck", None), (4, 8), H, (0, 0), 6.0) is None
    with pytest.raises(FormatError, match="negative example 0"):
        check_negatives([{**rec, "u": [-1.0, 4.0]}], "here")


# -- LEARCH with a stand-in for the physics -----------------------------------------------------


def _fields(seed: int, n: int = 20):
    rng = np.random.default_rng(seed)
    veg = np.clip(gaussian_filter(rng.standard_normal((n, n)), 2.0) * 2.5, 0, 1)
    hazard = (gaussian_filter(rng.standard_normal((n, n)), 1.5) > 0.4).astype(float)
    slope = np.clip(np.abs(gaussian_filter(rng.standard_normal((n, n)), 3.0)) * 2.0, 0, 0.5)
    return np.stack([veg, hazard, slope], axis=-1)


def _problem():
    """Two worlds whose demonstrations keep off the hazard (feature 1), which the physics
    below cannot cross."""
    maps, demos = [], []
    for k in range(2):
        f = _fields(k)
        maps.append(FeatureMap(f"w{k}", f, H))
        expert = 1.0 + 3.0 * f[..., 0] + 8.0 * f[..., 2] + 30.0 * f[..., 1]
        rng = np.random.default_rng(10 + k)
        starts, goals = rng.integers(0, 20, (12, 2)), rng.integers(0, 20, (12, 2))
        keep = np.abs(starts - goals).max(axis=1) >= 10
        for cells, _ in plan_many(expert, starts[keep], goals[keep], H):
            demos.append(Demo(f"w{k}", cells_to_polyline(cells, H)))
    return maps, demos


class HazardPhysics:
    """Fails a drive at the first hazard cell of its stretch; counts what it was asked."""

    def __init__(self, maps):
        self.hazard = {m.world_id: m.features[..., 1] > 0.5 for m in maps}
        self.calls, self.keys = 0, []

    def __call__(self, stretches):
        self.calls += 1
        out = []
        for s in stretches:
            self.keys.append(s.key())
            bad = np.flatnonzero(self.hazard[s.world_id][s.cells[:, 0], s.cells[:, 1]])
            if bad.size:
                out.append(DriveOutcome("stuck", tuple(cells_to_xy(s.cells[bad[0]], H))))
            else:
                out.append(DriveOutcome("reached", tuple(cells_to_xy(s.cells[-1], H))))
        return out


CONFIG = TrainConfig(
    iterations=8,
    mlp=MLPConfig(hidden=(4,)),
    validation_fraction=0.0,
    feedback_every=1,
    feedback_drives=10,
    feedback_cells=4,
)


def _hazard_ratio(model, maps):
    costs = [(model.cost(m.features), m.features[..., 1] > 0.5) for m in maps]
    return np.mean([c[h].mean() / c[~h].mean() for c, h in costs])


def test_failed_drives_raise_the_cost_of_what_the_demonstrations_never_showed():
    maps, demos = _problem()
    physics = HazardPhysics(maps)
    with_feedback = train(maps, demos, CONFIG, drive=physics)
    alone = train(maps, demos, TrainConfig(**{**CONFIG.__dict__, "feedback_every": 0}))
    history = with_feedback.history
    assert physics.calls == sum(h["drives"] > 0 for h in history) >= 2
    assert sum(h["drives"] for h in history) == len(physics.keys)
    assert len(physics.keys) == len(set(physics.keys))  # no stretch is driven twice
    negatives = with_feedback.training["feedback"]["negatives"]
    assert negatives and all(r["verdict"] == "stuck" for r in negatives)
    assert sum(h["drive_failures"] for h in history) == len(negatives)
    # one failure in the first round already teaches what LEARCH alone learns more slowly
    assert _hazard_ratio(with_feedback, maps) > 2 * _hazard_ratio(alone, maps)


def test_feedback_rounds_come_every_k_iterations():
    maps, demos = _problem()
    model = train(
        maps,
        demos,
        TrainConfig(**{**CONFIG.__dict__, "feedback_every": 2}),
        drive=HazardPhysics(maps),
    )
    assert all(h["drives"] == 0 for h in model.history if h["iteration"] % 2)
    assert any(h["drives"] > 0 for h in model.history)


def test_feedback_needs_a_drive_function_and_a_bad_one_is_caught():
    maps, demos = _problem()
    with pytest.raises(InputError, match="drive function"):
        train(maps, demos, CONFIG)
    with pytest.raises(InputError, match="outcomes"):
        train(maps, demos, CONFIG, drive=lambda stretches: [])
    with pytest.raises(InputError, match="feedback_cells"):
        TrainConfig(feedback_cells=1)


def test_resumed_feedback_run_equals_an_uninterrupted_one(tmp_path):
    maps, demos = _problem()
    whole = train(maps, demos, CONFIG, drive=HazardPhysics(maps))
    ckpt = tmp_path / "c.safetensors"
    half = TrainConfig(**{**CONFIG.__dict__, "iterations": 5})
    train(maps, demos, half, checkpoint=ckpt, drive=HazardPhysics(maps))
    physics = HazardPhysics(maps)
    resumed = train(maps, demos, CONFIG, checkpoint=ckpt, resume=True, drive=physics)
    assert physics.calls == sum(h["drives"] > 0 for h in resumed.history[5:])
    x = maps[0].features
    assert np.array_equal(whole.cost(x), resumed.cost(x))
    assert whole.training["feedback"] == resumed.training["feedback"]
    state, _ = read_checkpoint(ckpt, CONFIG.to_dict(), _digest_of(ckpt))
    assert state.negatives == whole.training["feedback"]["negatives"]


def _digest_of(path):
    import json

    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as handle:
        return json.loads(handle.metadata()["state"])["digest"]
