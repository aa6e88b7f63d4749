import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from skimage.graph import MCP_Geometric

from learch.errors import InputError, NoPathError
from learch.planning.paths import path_cost, visitation
from learch.planning.planner import default_eps, plan, plan_many

SQ2 = math.sqrt(2.0)
WALL = np.array([[1.0, 1.0, 1.0], [np.inf, np.inf, 1.0], [1.0, 1.0, 1.0]])


def _mcp_cost(cost, start, goal, cell_size=1.0):
    """skimage's cumulative cost at the goal; it marks impassable cells with inf."""
    c = np.where(np.isfinite(cost) & (cost > 0), cost, np.inf) * cell_size
    cum, _ = MCP_Geometric(c).find_costs([tuple(start)], [tuple(goal)])
    return cum[tuple(goal)]


def _csgraph_cost(cost, start, goal, cell_size=1.0):
    """scipy's Dijkstra on the explicit 8-connected graph without corner cutting."""
    rows, cols = cost.shape
    ok = np.isfinite(cost) & (cost > 0)
    idx = np.arange(rows * cols).reshape(rows, cols)
    src, dst, w = [], [], []
    for dr, dc in [(0, 1), (1, 0), (1, 1), (1, -1)]:
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a = (slice(r0, r1), slice(c0, c1))
        b = (slice(r0 + dr, r1 + dr), slice(c0 + dc, c1 + dc))
        edge = ok[a] & ok[b]
        if dr and dc:  # both cells beside a diagonal step must be passable
            edge &= ok[r0 + dr : r1 + dr, c0:c1] & ok[r0:r1, c0 + dc : c1 + dc]
        length = cell_size * (np.sqrt(2.0) if dr and dc else 1.0)
        src.append(idx[a][edge])
        dst.append(idx[b][edge])
        w.append(length * 0.5 * (cost[a][edge] + cost[b][edge]))
    src, dst, w = np.concatenate(src), np.concatenate(dst), np.concatenate(w)
    graph = coo_matrix((w, (src, dst)), shape=(rows * cols,) * 2).tocsr()
    dist = dijkstra(graph, directed=False, indices=start[0] * cols + start[1])
    return dist[goal[0] * cols + goal[1]]


def _assert_no_corner_cut(cells, cost):
    ok = np.isfinite(cost) & (cost > 0)
    a, b = cells[:-1], cells[1:]
    diag = np.all(a != b, axis=1)
    assert np.all(ok[b[diag, 0], a[diag, 1]] & ok[a[diag, 0], b[diag, 1]]), "a corner was cut"


def _assert_valid_path(cells, cost, start, goal):
    assert cells.dtype == np.int64 and cells.shape[1] == 2
    assert tuple(cells[0]) == tuple(start) and tuple(cells[-1]) == tuple(goal)
    step = np.abs(np.diff(cells, axis=0))
    assert np.all(step.max(axis=1) == 1), "every step goes to one of the 8 neighbours"
    values = cost[cells[:, 0], cells[:, 1]]
    assert np.all(np.isfinite(values) & (values > 0)), "an impassable cell was entered"


@pytest.mark.parametrize("heuristic", [False, True])
def test_wall_3x3_exact(heuristic):
    # No diagonal past the wall's end cell (1, 1): around by straight steps only.
    cells, total = plan(WALL, (0, 0), (2, 0), heuristic=heuristic)
    assert cells.tolist() == [[0, 0], [0, 1], [0, 2], [1, 2], [2, 2], [2, 1], [2, 0]]
    assert total == 6.0
    cells, total = plan(WALL, (0, 0), (2, 0), heuristic=heuristic, cut_corners=True)
    assert cells.tolist() == [[0, 0], [0, 1], [1, 2], [2, 1], [2, 0]]
    assert total == pytest.approx(2.0 + 2.0 * SQ2, rel=1e-15)


def test_diagonal_gap_between_impassable_cells():
    cost = np.array([[1.0, np.inf], [np.inf, 1.0]])
    with pytest.raises(NoPathError):
        plan(cost, (0, 0), (1, 1))
    cells, total = plan(cost, (0, 0), (1, 1), cut_corners=True)
    assert cells.tolist() == [[0, 0], [1, 1]] and total == pytest.approx(SQ2)


def test_exact_small_cases():
    cells, total = plan(np.ones((1, 5)), (0, 0), (0, 4), cell_size=4.0)
    assert cells.tolist() == [[0, i] for i in range(5)] and total == 16.0
    cells, total = plan(np.ones((3, 3)), (0, 0), (2, 2))
    assert cells.tolist() == [[0, 0], [1, 1], [2, 2]] and total == pytest.approx(2 * SQ2)
    # A straight step costs len * (C(a) + C(b)) / 2.
    assert plan(np.array([[1.0, 3.0]]), (0, 0), (0, 1), cell_size=2.0)[1] == 4.0
    # The cheap detour through the bottom row beats the costly middle row: 1+1+1+1 vs 10-ish.
    cost = np.array([[1.0, 9.0, 1.0], [1.0, 1.0, 1.0]])
    cells, total = plan(cost, (0, 0), (0, 2), heuristic=False)
    assert cells.tolist() == [[0, 0], [1, 1], [0, 2]] and total == pytest.approx(2 * SQ2)
    cells, total = plan(np.ones((2, 2)), (1, 1), (1, 1))
    assert cells.tolist() == [[1, 1]] and total == 0.0


@settings(max_examples=60, deadline=None)
@given(
    shape=st.tuples(st.integers(2, 14), st.integers(2, 14)),
    seed=st.integers(0, 2**32 - 1),
    cell_size=st.sampled_from([1.0, 0.5, 4.0]),
)
def test_optimal_cost_matches_skimage(shape, seed, cell_size):
    rng = np.random.default_rng(seed)
    cost = rng.uniform(0.05, 10.0, size=shape)
    start = tuple(int(v) for v in rng.integers(0, shape))
    goal = tuple(int(v) for v in rng.integers(0, shape))
    expected = _mcp_cost(cost, start, goal, cell_size)
    for heuristic in (False, True):
        cells, total = plan(cost, start, goal, cell_size, heuristic=heuristic)
        _assert_valid_path(cells, cost, start, goal)
        assert total == pytest.approx(expected, rel=1e-9, abs=1e-12)
        assert path_cost(cost, cells, cell_size) == pytest.approx(total, rel=1e-12, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(shape=st.tuples(st.integers(2, 12), st.integers(2, 12)), seed=st.integers(0, 2**32 - 1))
def test_impassable_never_entered(shape, seed):
    rng = np.random.default_rng(seed)
    cost = rng.uniform(0.5, 2.0, size=shape)
    blocked = rng.random(shape) < 0.35
    cost[blocked] = rng.choice([np.inf, np.nan, 0.0, -1.0, -np.inf], size=int(blocked.sum()))
    open_cells = np.argwhere(~blocked)
    if len(open_cells) < 2:
        return
    start, goal = (tuple(int(v) for v in open_cells[i]) for i in rng.choice(len(open_cells), 2))
    for cut_corners, oracle in ((False, _csgraph_cost), (True, _mcp_cost)):
        expected = oracle(cost, start, goal)
        for heuristic in (False, True):
            kwargs = {"heuristic": heuristic, "cut_corners": cut_corners}
            if np.isinf(expected):
                with pytest.raises(NoPathError, match="no path"):
                    plan(cost, start, goal, **kwargs)
                continue
            cells, total = plan(cost, start, goal, **kwargs)
            _assert_valid_path(cells, cost, start, goal)
            if not cut_corners:
                _assert_no_corner_cut(cells, cost)
            assert total == pytest.approx(expected, rel=1e-9)


def test_no_path_and_bad_endpoints():
    cost = np.ones((3, 3))
    cost[:, 1] = np.inf
    with pytest.raises(NoPathError, match=r"start \(0, 0\) and goal \(2, 2\)"):
        plan(cost, (0, 0), (2, 2))
    with pytest.raises(InputError, match=r"start \(0, 1\) is on an impassable cell"):
        plan(cost, (0, 1), (2, 2))
    with pytest.raises(InputError, match=r"goal \(3, 0\) lies outside the grid"):
        plan(cost, (0, 0), (3, 0))
    with pytest.raises(InputError, match="start"):
        plan(cost, (0.5, 0), (2, 2))
    with pytest.raises(InputError, match="cost must be a non-empty 2-D"):
        plan(np.ones(4), (0, 0), (0, 1))
    with pytest.raises(InputError, match="cell_size"):
        plan(np.ones((2, 2)), (0, 0), (1, 1), cell_size=0.0)


def test_zero_loss_changes_nothing():
    rng = np.random.default_rng(3)
    cost = rng.uniform(1.0, 5.0, size=(20, 20))
    base_cells, base_total = plan(cost, (0, 0), (19, 17))
    cells, total = plan(cost, (0, 0), (19, 17), loss=np.zeros_like(cost), margin=3.0)
    np.testing.assert_array_equal(cells, base_cells)
    assert total == base_total


def test_large_loss_pushes_the_path_off_the_example():
    cost = np.ones((15, 15))
    example, _ = plan(cost, (7, 0), (7, 14))
    loss = np.ones_like(cost)
    loss[example[:, 0], example[:, 1]] = 0.0
    cells, total = plan(cost, (7, 0), (7, 14), loss=loss, margin=10.0)
    on_example = {tuple(c) for c in example.tolist()}
    shared = [tuple(c) for c in cells.tolist() if tuple(c) in on_example]
    assert shared == [(7, 0), (7, 14)], "only the end cells stay on the example"
    eps = default_eps(cost)
    augmented = np.maximum(cost - 10.0 * loss, eps)
    assert total == pytest.approx(path_cost(augmented, cells), rel=1e-12)
    # The argmin under the augmented cost, checked by the skimage oracle.
    assert total == pytest.approx(_mcp_cost(augmented, (7, 0), (7, 14)), rel=1e-9)


def test_loss_clamp_and_bad_loss():
    cost = np.array([[2.0, 2.0, 2.0]])
    loss = np.array([[0.0, 1.0, 0.0]])
    _, total = plan(cost, (0, 0), (0, 2), loss=loss, margin=5.0, eps=0.25)
    assert total == pytest.approx(0.5 * (2.0 + 0.25) * 2)
    with pytest.raises(InputError, match="loss must have shape"):
        plan(cost, (0, 0), (0, 2), loss=np.zeros((2, 3)))
    with pytest.raises(InputError, match="loss must be finite"):
        plan(cost, (0, 0), (0, 2), loss=np.array([[0.0, np.nan, 0.0]]))
    with pytest.raises(InputError, match="margin"):
        plan(cost, (0, 0), (0, 2), loss=loss, margin=-1.0)
    with pytest.raises(InputError, match="eps"):
        plan(cost, (0, 0), (0, 2), loss=loss, eps=0.0)


def test_plan_many_matches_plan_in_order():
    rng = np.random.default_rng(5)
    cost = rng.uniform(0.5, 3.0, size=(30, 25))
    starts = rng.integers(0, (30, 25), size=(23, 2))
    goals = rng.integers(0, (30, 25), size=(23, 2))
    losses = rng.random((23, 30, 25))
    for kwargs, per_query in [({}, None), ({"loss": losses[0]}, None), ({"loss": losses}, 1)]:
        one = plan_many(cost, starts, goals, 2.0, workers=1, **kwargs)
        two = plan_many(cost, starts, goals, 2.0, workers=2, **kwargs)
        for q, ((c1, t1), (c2, t2)) in enumerate(zip(one, two, strict=True)):
            np.testing.assert_array_equal(c1, c2)
            assert t1 == t2
            loss = None if not kwargs else (losses[q] if per_query else losses[0])
            c, t = plan(cost, starts[q], goals[q], 2.0, loss=loss)
            np.testing.assert_array_equal(c1, c)
            assert t1 == t


def test_plan_many_errors():
    cost = np.ones((4, 4))
    cost[:, 2] = np.inf
    starts, goals = np.array([[0, 0], [0, 0]]), np.array([[3, 1], [3, 3]])
    with pytest.raises(NoPathError, match=r"query 1"):
        plan_many(cost, starts, goals)
    results = plan_many(cost, starts, goals, on_no_path="none")
    assert results[1] is None and results[0][1] == pytest.approx(2 + SQ2)
    with pytest.raises(InputError, match=r"goals\[1\] \(3, 2\) is on an impassable cell"):
        plan_many(cost, starts, [[3, 1], [3, 2]])
    with pytest.raises(InputError, match="starts has 2 rows but goals has 1"):
        plan_many(cost, starts, goals[:1])
    with pytest.raises(InputError, match="workers"):
        plan_many(cost, starts, goals, workers=0)
    assert plan_many(cost, np.zeros((0, 2), int), np.zeros((0, 2), int)) == []


def test_visitation_times_cost_is_path_cost():
    rng = np.random.default_rng(9)
    cost = rng.uniform(0.5, 3.0, size=(12, 9))
    cells, total = plan(cost, (0, 0), (11, 8), cell_size=4.0)
    vis = visitation(cells, cost.shape, 4.0)
    assert (vis * cost).sum() == pytest.approx(total, rel=1e-12)
    assert np.count_nonzero(vis) == len(cells)


def test_kernels_are_gil_free_and_cached_on_disk():
    from learch.planning import _kernels as kernels

    for fn in (kernels.plan_batch, kernels.framed_cost, kernels.landmark_costs, kernels._search):
        assert fn.targetoptions["nogil"] is True
        assert type(fn._cache).__name__ == "FunctionCache", "compiled code is cached (cache=True)"


def test_astar_heuristic_under_loss_stays_optimal():
    rng = np.random.default_rng(11)
    cost = rng.uniform(1.0, 4.0, size=(25, 25))
    loss = rng.random((25, 25))
    for margin in (0.0, 0.5, 3.0):
        a = plan(cost, (0, 0), (24, 20), 2.0, loss=loss, margin=margin)[1]
        d = plan(cost, (0, 0), (24, 20), 2.0, loss=loss, margin=margin, heuristic=False)[1]
        augmented = np.maximum(cost - margin * loss, default_eps(cost))
        assert a == pytest.approx(d, rel=1e-12)
        assert a == pytest.approx(_mcp_cost(augmented, (0, 0), (24, 20), 2.0), rel=1e-9)


def test_end_cells_in_every_form_plan_alike():
    rng = np.random.default_rng(13)
    cost = rng.uniform(0.5, 3.0, size=(9, 11))
    cost[4, 2:9] = np.inf
    expected_cells, expected_total = plan(cost, (0, 0), (8, 10))
    forms = [
        ((0, 0), (8, 10)),
        ([0, 0], [8, 10]),
        ((np.int32(0), np.int64(0)), (np.uint8(8), np.int16(10))),
        (np.array([0, 0]), np.array([8, 10], dtype=np.uint32)),
    ]
    for start, goal in forms:
        cells, total = plan(cost, start, goal)
        np.testing.assert_array_equal(cells, expected_cells)
        assert total == expected_total
    for start in [(0.0, 0), np.array([0.0, 0.0]), (0, 0, 0), [[0, 0]], "ab"]:
        with pytest.raises(InputError, match="start"):
            plan(cost, start, (8, 10))
    for goal, message in [
        (np.array([4, 2]), r"goal \(4, 2\) is on an impassable cell"),
        ([9, 0], r"goal \(9, 0\) lies outside the grid"),
        (np.array([0, -1]), r"goal \(0, -1\) lies outside the grid"),
    ]:
        with pytest.raises(InputError, match=message):
            plan(cost, (0, 0), goal)


def test_framed_kernel_writes_the_frame_and_impassable_cells_as_inf():
    from learch.planning import _kernels as kernels

    cost = np.array([[2.0, np.nan, 0.0], [-1.0, 3.0, np.inf]])
    loss = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 0.0]])
    out = np.full((4 * 5, 2), 7.0)
    lowest, every = kernels.framed_cost(cost, loss, True, 2.0, 0.25, out)
    grid = out[:, 0].reshape(4, 5)
    inf = np.inf
    expected = [[inf] * 5, [inf, 0.25, inf, inf, inf], [inf, inf, 2.0, inf, inf], [inf] * 5]
    np.testing.assert_array_equal(grid, expected)
    assert np.all(out[:, 1] == 7.0), "the distance column is left alone"
    assert (lowest, every) == (0.25, False)
    lowest, every = kernels.framed_cost(np.ones((1, 2)), loss, False, 0.0, 1.0, out[:12])
    assert (lowest, every) == (1.0, True)


@settings(max_examples=40, deadline=None)
@given(
    shape=st.tuples(st.integers(1, 16), st.integers(1, 16)),
    seed=st.integers(0, 2**32 - 1),
    n_marks=st.sampled_from([1, 3, 8]),
    blocked=st.sampled_from([0.0, 0.3]),
    with_loss=st.booleans(),
)
def test_landmarks_keep_the_optimal_costs(shape, seed, n_marks, blocked, with_loss):
    # ALT bounds on top of the octile one: the same optimum, also across components.
    rng = np.random.default_rng(seed)
    cost = rng.uniform(0.2, 10.0, size=shape)
    cost[rng.random(shape) < blocked] = np.inf
    open_cells = np.argwhere(np.isfinite(cost))
    if len(open_cells) == 0:
        return
    starts = open_cells[rng.integers(0, len(open_cells), size=12)]
    goals = open_cells[rng.integers(0, len(open_cells), size=12)]
    kwargs = {"loss": rng.random(shape), "margin": 3.0} if with_loss else {}
    base = plan_many(cost, starts, goals, 2.0, on_no_path="none", **kwargs)
    alt = plan_many(cost, starts, goals, 2.0, on_no_path="none", landmarks=n_marks, **kwargs)
    augmented = np.maximum(cost - 3.0 * kwargs["loss"], default_eps(cost)) if with_loss else cost
    for q, (b, a) in enumerate(zip(base, alt, strict=True)):
        assert (a is None) == (b is None)
        if a is None:
            continue
        cells, total = a
        _assert_valid_path(cells, cost, starts[q], goals[q])
        _assert_no_corner_cut(cells, cost)
        assert total == pytest.approx(b[1], rel=1e-12, abs=1e-12)
        assert path_cost(augmented, cells, 2.0) == pytest.approx(total, rel=1e-12, abs=1e-12)


def test_landmarks_match_the_skimage_oracle_and_check_their_arguments():
    rng = np.random.default_rng(17)
    cost = rng.uniform(1.0, 10.0, size=(30, 30))
    starts = rng.integers(0, 30, size=(20, 2))
    goals = rng.integers(0, 30, size=(20, 2))
    results = plan_many(cost, starts, goals, landmarks=4)
    for (cells, total), s, g in zip(results, starts, goals, strict=True):
        _assert_valid_path(cells, cost, s, g)
        assert total == pytest.approx(_mcp_cost(cost, s, g), rel=1e-9, abs=1e-12)
    with pytest.raises(InputError, match="landmarks must be an integer"):
        plan_many(cost, starts, goals, landmarks=1.5)
    with pytest.raises(InputError, match=r"landmarks must be in \[0, 64\]"):
        plan_many(cost, starts, goals, landmarks=-1)
    with pytest.raises(InputError, match="heuristic=False"):
        plan_many(cost, starts, goals, landmarks=2, heuristic=False)
    with pytest.raises(InputError, match="one cost for all queries"):
        plan_many(cost, starts, goals, loss=rng.random((20, 30, 30)), landmarks=2)


def test_landmark_costs_are_the_costs_from_far_landmarks():
    from learch.planning import _kernels as kernels

    cost = np.ones((1, 5))
    marks = kernels.landmark_costs(cost, np.zeros((1, 5)), False, 0.0, 1.0, False, 1, 3, 1.0)
    framed = marks.reshape(3, 7, 3)[1, 1:-1]  # the one row of cells, without the frame
    # From cell 1 the farthest is cell 4, then cell 0 (farthest from {4}), then cell 2.
    np.testing.assert_array_equal(framed[:, 0], [4, 3, 2, 1, 0])
    np.testing.assert_array_equal(framed[:, 1], [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(framed[:, 2], [2, 1, 0, 1, 2])
    assert np.all(np.isinf(marks.reshape(3, 7, 3)[0])), "the frame is never reached"


def test_ties_are_broken_as_the_documented_runs_broke_them():
    """On uniform costs every cell is reached by many equally long paths whose step costs sum
    in other orders, so rounding offers settled cells lower costs by an ulp; the planner must
    refuse them, or the path it returns among the tied ones changes and seeded results with
    it. The digest is that of the planner the documented results were measured with."""
    import hashlib

    rng = np.random.default_rng(7)
    digest = hashlib.sha256()
    for cost in (
        np.ones((40, 60)),
        np.full((40, 60), 2.5),
        np.where(rng.random((40, 60)) < 0.15, np.inf, 1.0),
    ):
        free = np.argwhere(np.isfinite(cost))
        starts = free[rng.integers(0, len(free), 25)]
        goals = free[rng.integers(0, len(free), 25)]
        for heuristic in (True, False):
            for found in plan_many(cost, starts, goals, heuristic=heuristic, workers=1):
                cells = b"none" if found is None else found[0].astype(np.int64).tobytes()
                digest.update(cells)
    assert digest.hexdigest() == "7c11b0ab4ae97b476f1db870f42916ade04138902b301e03e6252cf69adbc25a"
