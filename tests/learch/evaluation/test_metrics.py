import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from learch.errors import InputError
from learch.evaluation.metrics import (
    METRICS,
    cost_ratio,
    evaluate_paths,
    mismatch,
    modified_hausdorff,
    precision,
    precision_within_one,
    relative_mismatch,
    summarize,
)

# A diagonal example and a planned path that leaves it for two cells in the middle.
EXAMPLE = np.array([[0, 0], [1, 1], [2, 2], [3, 3], [4, 4]])
PLANNED = np.array([[0, 0], [1, 1], [1, 2], [2, 3], [3, 3], [4, 4]])

cells = arrays(
    np.int64,
    st.tuples(st.integers(1, 12), st.just(2)),
    elements=st.integers(-20, 20),
)
points = arrays(
    np.float64,
    st.tuples(st.integers(1, 12), st.just(2)),
    elements=st.floats(-100, 100, allow_nan=False),
)


def test_exact_small_case():
    # (1, 2) and (2, 3) are off the example; both touch it diagonally or sideways.
    assert precision(PLANNED, EXAMPLE) == pytest.approx(4 / 6)
    assert precision_within_one(PLANNED, EXAMPLE) == 1.0
    assert mismatch(PLANNED, EXAMPLE) == 2
    assert relative_mismatch(PLANNED, EXAMPLE) == pytest.approx(2 / 5)
    far = np.array([[0, 0], [0, 2], [0, 3]])
    # (0, 2) touches (1, 1) diagonally; (0, 3) is at least 2 cells from every example cell.
    assert precision_within_one(far, EXAMPLE) == pytest.approx(2 / 3)


def test_modified_hausdorff_exact():
    a = np.array([[0.0, 0.0], [4.0, 0.0], [8.0, 0.0]])
    b = np.array([[0.0, 3.0], [8.0, 3.0]])
    # a -> b: 3, 5, 3 (mean 11/3); b -> a: 3, 3 (mean 3).
    assert modified_hausdorff(a, b) == pytest.approx(11 / 3)
    assert modified_hausdorff(b, a) == pytest.approx(11 / 3)


def test_cost_ratio_uses_step_length_times_mean_cost():
    cost = np.array([[1.0, 2.0, 4.0], [1.0, 1.0, 1.0], [9.0, 9.0, 1.0]])
    h = 2.0
    example = np.array([[0, 0], [1, 1], [2, 2]])  # two diagonal steps
    planned = np.array([[0, 0], [0, 1], [0, 2], [1, 2], [2, 2]])  # four straight steps
    c_example = math.sqrt(2) * h * ((1 + 1) / 2 + (1 + 1) / 2)
    c_planned = h * ((1 + 2) / 2 + (2 + 4) / 2 + (4 + 1) / 2 + (1 + 1) / 2)
    assert cost_ratio(cost, planned, example, h) == pytest.approx(c_planned / c_example)
    assert cost_ratio(cost, example, example, h) == 1.0
    blocked = cost.copy()
    blocked[0, 1] = np.inf
    assert cost_ratio(blocked, planned, example, h) == math.inf
    with pytest.raises(InputError, match="leaves"):
        cost_ratio(cost, np.array([[0, 0], [0, 3]]), example, h)


def test_bad_paths_are_refused_with_the_argument_name():
    with pytest.raises(InputError, match="planned"):
        precision(np.zeros((0, 2), dtype=int), EXAMPLE)
    with pytest.raises(InputError, match="example"):
        precision(PLANNED, np.zeros((3, 3), dtype=int))
    with pytest.raises(InputError, match="integer"):
        mismatch(PLANNED + 0.5, EXAMPLE)
    with pytest.raises(InputError, match="finite"):
        modified_hausdorff(np.array([[np.nan, 0.0]]), np.array([[0.0, 0.0]]))


@settings(max_examples=60, deadline=None)
@given(cells, cells)
def test_precision_properties(planned, example):
    p = precision(planned, example)
    p1 = precision_within_one(planned, example)
    assert 0.0 <= p <= p1 <= 1.0
    assert precision(planned, planned) == 1.0
    assert mismatch(planned, example) == round((1 - p) * len(planned))
    # Brute-force oracle of the within-one count (Chebyshev distance <= 1).
    cheb = np.abs(planned[:, None, :] - example[None, :, :]).max(axis=2)
    assert p1 == pytest.approx(np.mean(cheb.min(axis=1) <= 1))


def _brute_mhd(a, b):
    d = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2))
    return max(d.min(axis=1).mean(), d.min(axis=0).mean())


@settings(max_examples=60, deadline=None)
@given(points, points)
def test_modified_hausdorff_matches_brute_force_and_is_symmetric(a, b):
    d = modified_hausdorff(a, b)
    assert d == pytest.approx(_brute_mhd(a, b), rel=1e-9, abs=1e-9)
    assert d == pytest.approx(modified_hausdorff(b, a), rel=1e-12, abs=1e-12)
    assert modified_hausdorff(a, a) == 0.0


def test_summarize_is_deterministic_per_seed_and_brackets_the_median():
    rng = np.random.default_rng(3)
    x = rng.exponential(size=101)
    s0 = summarize(x, seed=0, n_boot=500)
    assert s0 == summarize(x, seed=0, n_boot=500)
    assert s0["ci95"] != summarize(x, seed=1, n_boot=500)["ci95"]
    assert s0["median"] == pytest.approx(np.median(x))
    assert s0["mean"] == pytest.approx(np.mean(x))
    assert s0["n"] == 101
    lo, hi = s0["ci95"]
    assert lo < s0["median"] < hi


def test_summarize_constant_values_and_edge_cases():
    assert summarize([2.0] * 7, n_boot=10) == {
        "median": 2.0,
        "ci95": [2.0, 2.0],
        "mean": 2.0,
        "n": 7,
    }
    assert summarize([]) == {"median": None, "ci95": [None, None], "mean": None, "n": 0}
    assert summarize([1.0, math.inf, math.inf], n_boot=10)["median"] is None
    with pytest.raises(InputError, match="NaN"):
        summarize([1.0, math.nan])
    with pytest.raises(InputError, match="n_boot"):
        summarize([1.0], n_boot=0)


def test_evaluate_paths_table_is_json_safe():
    cost = np.ones((5, 5))
    cost[1, 3] = np.inf  # PLANNED's step (1, 2) -> (2, 3) slips past it; EXAMPLE stays clear
    out = evaluate_paths(
        [PLANNED, EXAMPLE], [EXAMPLE, EXAMPLE], 4.0, true_costs=[cost, cost], n_boot=50
    )
    json.dumps(out, allow_nan=False)
    assert out["n"] == 2
    assert set(out["per_trajectory"]) == set(METRICS)
    assert out["per_trajectory"]["mismatch"] == [2, 0]
    assert out["per_trajectory"]["cost_ratio"] == [None, 1.0]
    assert out["per_trajectory"]["precision"] == pytest.approx([4 / 6, 1.0])
    assert out["summary"]["precision_within_one"]["median"] == 1.0
    without = evaluate_paths([PLANNED], [EXAMPLE], 4.0, n_boot=10)
    assert "cost_ratio" not in without["summary"]
    with pytest.raises(InputError, match="pair up"):
        evaluate_paths([PLANNED], [], 4.0)
    blocked = np.ones((5, 5))
    blocked[2, 2] = np.inf  # on EXAMPLE itself: its true cost is not defined
    with pytest.raises(InputError, match=r"path 1: example path crosses an impassable cell"):
        evaluate_paths([EXAMPLE, PLANNED], [PLANNED, EXAMPLE], 4.0, true_costs=[cost, blocked])


def test_cost_ratio_follows_the_planners_corner_rule():
    # The diagonal (0, 0) -> (1, 1) slips between the impassable (0, 1) and the open (1, 0).
    cost = np.array([[1.0, np.inf, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    around = np.array([[0, 0], [1, 0], [1, 1]])
    diagonal = np.array([[0, 0], [1, 1]])
    assert cost_ratio(cost, diagonal, around, 1.0) == math.inf
    assert cost_ratio(cost, diagonal, around, 1.0, cut_corners=True) == pytest.approx(
        math.sqrt(2) / 2
    )
    # A diagonal between two open cells is fine either way.
    clear = np.array([[1, 1], [2, 2]])
    assert cost_ratio(cost, clear, clear, 1.0) == 1.0
