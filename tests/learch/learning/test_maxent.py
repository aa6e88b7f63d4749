"""MaxEnt IRL on the grid: the soft values, visitations and NLL gradient against an independent
dense computation of log Z (linear algebra over all walks), finite differences and autograd."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from learch.errors import InputError
from learch.learning.maxent import grid_steps, nll_and_gradient, path_nll, soft_paths
from learch.planning.planner import plan, visitation


def _dense_log_z(cost: torch.Tensor, goal: tuple[int, int], h: float) -> torch.Tensor:
    """log Z(s) of every cell by the dense solve Z = (I − A)⁻¹ e_g, A[s, b] = exp(−c(s → b)) for
    s ≠ g, written from the definition (no shared code with the module under test)."""
    rows, cols = cost.shape
    n = rows * cols
    a = torch.zeros((n, n), dtype=torch.float64)
    g = goal[0] * cols + goal[1]
    for r in range(rows):
        for c in range(cols):
            s = r * cols + c
            if s == g:
                continue
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    rr, cc = r + dr, c + dc
                    if (dr, dc) == (0, 0) or not (0 <= rr < rows and 0 <= cc < cols):
                        continue
                    step = h * (2**0.5 if dr and dc else 1.0)
                    a[s, rr * cols + cc] = torch.exp(-step * (cost[r, c] + cost[rr, cc]) / 2)
    e = torch.zeros(n, dtype=torch.float64)
    e[g] = 1.0
    z = torch.linalg.solve(torch.eye(n, dtype=torch.float64) - a, e)
    return torch.log(z).reshape(rows, cols)


def _costs(seed: int, shape=(3, 4), low=0.8, high=2.5) -> np.ndarray:
    return np.random.default_rng(seed).uniform(low, high, shape)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_log_z_matches_the_dense_solve(seed):
    cost, h = _costs(seed, (4, 4)), 1.5
    goal = (3, 2)
    starts = np.array([(r, c) for r in range(4) for c in range(4)])
    soft = soft_paths(cost, goal, starts, h)
    dense = _dense_log_z(torch.from_numpy(cost), goal, h).numpy()
    assert soft.converged
    np.testing.assert_allclose(soft.log_z, dense.ravel(), rtol=1e-11, atol=1e-11)
    assert soft.log_z[3 * 4 + 2] == pytest.approx(0.0, abs=1e-14)  # V(goal) = 0


def test_soft_values_solve_the_soft_bellman_equation():
    """V(s) = softmin_b (c(s → b) + V(b)), V(g) = 0, checked cell by cell on a 4 x 4 grid."""
    cost, h, goal = _costs(5, (4, 4)), 1.0, (0, 3)
    starts = np.array([(r, c) for r in range(4) for c in range(4)])
    v = -soft_paths(cost, goal, starts, h).log_z.reshape(4, 4)
    for r in range(4):
        for c in range(4):
            if (r, c) == goal:
                continue
            terms = [
                (2**0.5 if dr and dc else 1.0) * h * (cost[r, c] + cost[r + dr, c + dc]) / 2
                + v[r + dr, c + dc]
                for dr in (-1, 0, 1)
                for dc in (-1, 0, 1)
                if (dr, dc) != (0, 0) and 0 <= r + dr < 4 and 0 <= c + dc < 4
            ]
            assert v[r, c] == pytest.approx(-np.log(np.sum(np.exp(-np.array(terms)))), abs=1e-11)


@pytest.mark.parametrize("seed", [0, 3])
def test_expected_visitation_is_minus_the_derivative_of_log_z(seed):
    """(a) E[u(k)] = −∂ log Z(s₀)/∂C(k), by central finite differences of the module's log Z."""
    cost, h, goal, start = _costs(seed), 2.0, (2, 3), (0, 0)
    soft = soft_paths(cost, goal, [start], h)
    step = 1e-6
    fd = np.zeros_like(cost)
    for k in np.ndindex(cost.shape):
        up, down = cost.copy(), cost.copy()
        up[k] += step
        down[k] -= step
        fd[k] = -(
            soft_paths(up, goal, [start], h).log_z[0] - soft_paths(down, goal, [start], h).log_z[0]
        ) / (2 * step)
    np.testing.assert_allclose(soft.visitation[0], fd, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("seed", [0, 4])
def test_nll_gradient_matches_autograd_of_the_dense_log_z(seed):
    """(b) ∂NLL/∂C = u_demo − E[u] against torch autograd of cost(ζ) + dense log Z(s₀)."""
    cost, h = _costs(seed), 1.0
    paths = [
        np.array([[0, 0], [1, 1], [1, 2], [2, 3]]),
        np.array([[2, 0], [1, 0], [1, 1], [1, 2], [2, 3]]),  # shares the goal
        np.array([[0, 3], [0, 2], [1, 1], [1, 2], [1, 1], [2, 1]]),  # a cycle, another goal
    ]
    nll, grad = nll_and_gradient(cost, paths, h)
    c = torch.tensor(cost, requires_grad=True)
    total = torch.zeros((), dtype=torch.float64)
    for i, cells in enumerate(paths):
        log_z = _dense_log_z(c, tuple(cells[-1]), h)[tuple(cells[0])]
        steps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
        lens = torch.tensor(np.where(steps == 2, 2**0.5, 1.0) * h)
        values = c[cells[:, 0], cells[:, 1]]
        one = torch.sum(lens * (values[:-1] + values[1:]) / 2) + log_z
        assert nll[i] == pytest.approx(float(one.detach()), abs=1e-10)
        total = total + one
    total.backward()
    np.testing.assert_allclose(grad, c.grad.numpy(), rtol=1e-9, atol=1e-10)


def test_nll_gradient_matches_finite_differences():
    cost, h = _costs(7, (3, 3)), 1.0
    paths = [np.array([[0, 0], [1, 1], [2, 2]]), np.array([[2, 0], [2, 1], [1, 2]])]
    _, grad = nll_and_gradient(cost, paths, h)
    step = 1e-6
    for k in np.ndindex(cost.shape):
        up, down = cost.copy(), cost.copy()
        up[k] += step
        down[k] -= step
        fd = (path_nll(up, paths, h).sum() - path_nll(down, paths, h).sum()) / (2 * step)
        assert grad[k] == pytest.approx(fd, rel=1e-6, abs=1e-8)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    rows=st.integers(1, 5),
    cols=st.integers(2, 5),
    h=st.sampled_from([0.5, 1.0, 4.0]),
)
def test_visitation_properties(seed, rows, cols, h):
    rng = np.random.default_rng(seed)
    cost = rng.uniform(2.5 / h, 6.0 / h, (rows, cols))  # steps of cost >= 2.5: the sum converges
    cost[rng.random((rows, cols)) < 0.15] = np.inf
    cost[0, 0] = cost[rows - 1, cols - 1] = 1.0 / h + 2.0
    goal, start = (rows - 1, cols - 1), (0, 0)
    soft = soft_paths(cost, goal, [start], h)
    assert soft.converged
    if not np.isfinite(soft.log_z[0]):  # walled off: no walk, nothing visited
        assert soft.log_z[0] == -np.inf and not soft.visits.any()
        return
    d, u = soft.visits[0], soft.visitation[0]
    assert (d >= 0).all() and (u >= 0).all()
    assert d[goal] == pytest.approx(1.0, rel=1e-9)
    assert d[start] >= 1.0 - 1e-9
    assert not d[~np.isfinite(cost)].any()
    # the soft value lies below the cheapest path's cost, and a walk is at least as long as
    # that cost over the highest cell cost
    _, best = plan(cost, start, goal, h, heuristic=False)
    assert -soft.log_z[0] <= best + 1e-9
    assert u.sum() >= best / cost[np.isfinite(cost)].max() - 1e-9


def test_large_cost_scale_concentrates_on_the_optimal_path():
    """With the costs scaled by t → ∞ the MaxEnt distribution collapses onto the optimal path
    of the planner (§8's limit), and the NLL of that path goes to 0."""
    cost = _costs(11, (5, 6), 1.0, 3.0)
    cells, _ = plan(cost, (0, 0), (4, 5), 1.0, heuristic=False)
    for t in (1.0, 30.0):
        soft = soft_paths(t * cost, (4, 5), [(0, 0)], 1.0)
        gap = np.abs(soft.visitation[0] - visitation(cells, cost.shape, 1.0)).sum()
        if t > 1:
            assert gap < 1e-6
            assert path_nll(t * cost, [cells], 1.0)[0] < 1e-6


def test_costs_too_low_diverge():
    soft = soft_paths(np.full((4, 4), 0.05), (3, 3), [(0, 0)], 1.0)
    assert not soft.converged and soft.log_z[0] == np.inf
    assert path_nll(np.full((4, 4), 0.05), [np.array([[0, 0], [1, 1]])], 1.0)[0] == np.inf


def test_impossible_demonstrations_have_infinite_nll():
    cost = np.ones((2, 2))
    cost[0, 1] = np.inf
    # enters an impassable cell; cuts the corner between (0, 1) and ... (1, 0) is passable but the
    # diagonal (0, 0) -> (1, 1) passes (0, 1), impassable
    nll = path_nll(cost, [np.array([[0, 0], [0, 1], [1, 1]]), np.array([[0, 0], [1, 1]])])
    assert nll.tolist() == [np.inf, np.inf]
    assert np.isfinite(path_nll(cost, [np.array([[0, 0], [1, 0], [1, 1]])])[0])


def test_a_demonstration_is_cut_at_its_first_arrival():
    cost = np.ones((1, 3))
    once = path_nll(cost, [np.array([[0, 0], [0, 1], [0, 2]])])
    again = path_nll(cost, [np.array([[0, 0], [0, 1], [0, 2], [0, 1], [0, 2]])])
    assert once == pytest.approx(again)


def test_grid_steps_follow_the_corner_rule():
    ok = np.ones((3, 3), dtype=bool)
    assert len(grid_steps(ok)[0]) == 2 * (2 * 3 * 2 + 2 * 2 * 2)  # 12 straight, 8 diagonal pairs
    ok[1, 1] = False
    src, dst, length = grid_steps(ok, 2.0)
    assert 4 not in src and 4 not in dst
    assert set(np.round(length, 9)) == {2.0}  # every diagonal passes the blocked centre


def test_bad_input_is_refused():
    with pytest.raises(InputError, match="impassable"):
        soft_paths(np.array([[1.0, np.inf]]), (0, 1), [(0, 0)])
    with pytest.raises(InputError, match="goal"):
        soft_paths(np.ones((2, 2)), (5, 0), [(0, 0)])
    with pytest.raises(InputError, match="different"):
        path_nll(np.ones((2, 2)), [np.array([[0, 0], [0, 1], [0, 0]])])
    with pytest.raises(InputError, match="NaN"):
        path_nll(np.full((2, 2), np.nan), [np.array([[0, 0], [0, 1]])])


@pytest.mark.parametrize("shape", [(4, 7), (7, 4)])
def test_cells_walled_in_by_the_corner_rule_reach_nothing(shape):
    cost = _costs(9, shape)
    cost[1, 1:3] = np.inf
    cost[2, 0] = cost[0, 2] = np.inf  # (0, 0), (0, 1), (1, 0) walled in by the corner rule
    goal, starts = (shape[0] - 1, shape[1] - 1), np.array([(0, 0), (0, 1), (3, 3)])
    soft = soft_paths(cost, goal, starts, 2.0)
    assert soft.converged
    assert soft.log_z[:2].tolist() == [-np.inf, -np.inf] and np.isfinite(soft.log_z[2])
    assert not soft.visits[:2].any() and soft.visits[2][goal] == pytest.approx(1.0)


def test_many_tied_cheapest_paths_keep_their_accuracy():
    """Uniform costs: the scaled system holds many entries of 1 off the diagonal (every tied
    cheapest step; on the demo's 50 x 50 grids a band LU with partial pivoting lost digits
    there); the NLL still matches the dense solve."""
    cost, h, goal = np.full((24, 24), 1.0), 4.0, (23, 20)
    cells = np.array([[k, k] for k in range(21)] + [[21, 20], [22, 20], [23, 20]])
    dense = _dense_log_z(torch.from_numpy(cost), goal, h)[0, 0].item()
    want = path_cost_of(cost, cells, h) + dense
    assert path_nll(cost, [cells], h)[0] == pytest.approx(want, rel=1e-12)


def path_cost_of(cost, cells, h):
    steps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
    lens = np.where(steps == 2, 2**0.5, 1.0) * h
    values = cost[cells[:, 0], cells[:, 1]]
    return float(np.sum(lens * (values[:-1] + values[1:]) / 2))
