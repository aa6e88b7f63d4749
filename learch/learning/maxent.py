"""Deep maximum-entropy IRL on the planning grid (docs/formulation.md §8), beside LEARCH.

The path distribution
---------------------
A cost map ``C`` (per metre, ``(R, C)``) on the 8-connected grid of :mod:`learch.planning.planner`
defines, for a start ``s₀`` and a goal ``g``, the distribution ``P(ζ) ∝ exp(−cost(ζ))`` over every
walk ``ζ`` from ``s₀`` that ends on reaching ``g`` (cycles included). A step ``a → b`` costs
``c(a → b) = len(a, b) · (C(a) + C(b)) / 2``, the planner's convention; impassable cells (a cost
not finite or ``<= 0``) are never entered, and a diagonal step needs both cells it passes between
to be passable (the planner's corner rule). The goal is absorbing: no step leaves it, so a walk
ends the first time it reaches ``g``.

Sign convention: the soft value ``V(s) = −log Z(s)`` with ``Z(s) = Σ_{walks s → g} exp(−cost)``
is a soft *cost to go*, ``V(g) = 0`` and ``V(s) = softmin_b (c(s → b) + V(b))``, where
``softmin(z) = −log Σ exp(−z)``; it lies below the cheapest path's cost.

How it is computed
------------------
``Z`` solves the linear system ``Z = A Z + e_g`` with ``A[s, b] = exp(−c(s → b))`` for ``s ≠ g``;
the sum over walks converges iff the spectral radius of ``A`` is below 1 (costs too low make it
diverge, and then ``log Z = +inf``). Rather than iterating the soft Bellman equation to a
fixed point (whose number of sweeps grows with the grid's diameter), the system is solved
exactly by one sparse LU factorisation per goal (SuperLU, ``scipy.sparse.linalg.splu``, with
diagonal pivots: see :func:`_factorise`). To keep ``exp(−cost)`` of long paths from
underflowing it is solved for ``Z̃ = Z · exp(φ)``, with ``φ`` the exact cheapest cost to the
goal (Dijkstra): ``Z̃ = Ã Z̃ + e_g`` with
``Ã[s, b] = exp(−c(s → b) − φ(b) + φ(s)) <= 1``, and then ``Z̃ >= 1`` on every cell that reaches
the goal. A solution with ``Z̃ >= 1`` everywhere certifies the convergence (for an irreducible
nonnegative matrix, a positive ``x`` with ``(I − Ã) x >= 0``, not 0, exists only when its
spectral radius is below 1); anything else is reported as divergence.

The policy is ``π(b | s) = Ã[s, b] Z̃(b) / Z̃(s)``, and the expected visits ``D`` solve
``D = e_{s₀} + Πᵀ D``. Since ``I − Πᵀ = diag(Z̃) (I − Ã)ᵀ diag(Z̃)⁻¹``, the same factorisation
gives them: ``W = (I − Ã)⁻ᵀ e_{s₀}``, ``D = Z̃ ⊙ W / Z̃(s₀)``, and the expected flow of a step
``s → b`` is ``W(s) Ã[s, b] Z̃(b) / Z̃(s₀)``. Demonstrations that share a goal share the
factorisation; each start costs one more triangular solve.

The likelihood and its gradient
-------------------------------
The negative log-likelihood of a demonstration ``ζ`` is ``NLL = cost(ζ) + log Z(s₀) =
cost(ζ) − V(s₀) >= 0``. Its derivative with respect to a cell's cost is ``∂NLL/∂C(k) = u_ζ(k) −
E_P[u(k)]``, where ``u(k)`` is the half-length of a walk's steps that touch ``k``
(:func:`learch.planning.paths.visitation`, the ``U`` of LEARCH), and its expectation sums the
expected flows of the steps into and out of ``k`` times half their length. A demonstration that
reaches its goal early is cut there (the walk ends at the goal); one that enters an impassable
cell or cuts a forbidden corner has probability 0 (``NLL = inf``).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra
from scipy.sparse.linalg import splu

from learch.errors import InputError
from learch.grid import check_cell_size, check_cells
from learch.planning.paths import check_path, path_cost, visitation

__all__ = [
    "STOP_REASONS",
    "MaxEntLog",
    "SoftPaths",
    "base_cost",
    "grid_steps",
    "nll_and_gradient",
    "path_nll",
    "soft_paths",
    "train_maxent",
]

log = logging.getLogger(__name__)

_OFFSETS = ((0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))
_CERTIFY = 1e-9
"""Slack of the convergence certificate ``Z̃ >= 1``: rounding of the LU solve."""


def grid_steps(
    passable: np.ndarray, cell_size: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every allowed step of the 8-connected grid between passable cells.

    Parameters
    ----------
    passable : (R, C) bool
    cell_size : float
        Metres per cell.

    Returns
    -------
    src, dst : (E,) int64
        Flat indices (``row * C + col``) of each step's cells; both directions of a step appear.
    length : (E,) float64, metres

    Examples
    --------
    >>> src, dst, length = grid_steps(np.array([[True, True], [True, False]]))
    >>> sorted(zip(src.tolist(), dst.tolist()))
    [(0, 1), (0, 2), (1, 0), (2, 0)]
    """
    ok = np.asarray(passable, dtype=bool)
    rows, cols = ok.shape
    idx = np.arange(rows * cols).reshape(rows, cols)
    srcs, dsts, lens = [], [], []
    for dr, dc in _OFFSETS:
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        if r1 <= r0 or c1 <= c0:
            continue
        a = (slice(r0, r1), slice(c0, c1))
        b = (slice(r0 + dr, r1 + dr), slice(c0 + dc, c1 + dc))
        allowed = ok[a] & ok[b]
        if dr and dc:  # the corner rule: both cells the diagonal passes between
            allowed &= ok[r0 + dr : r1 + dr, c0:c1] & ok[r0:r1, c0 + dc : c1 + dc]
        srcs.append(idx[a][allowed])
        dsts.append(idx[b][allowed])
        lens.append(np.full(int(allowed.sum()), np.sqrt(2.0) if dr and dc else 1.0))
    h = check_cell_size(cell_size)
    return np.concatenate(srcs), np.concatenate(dsts), np.concatenate(lens) * h


@dataclass(frozen=True)
class SoftPaths:
    """The MaxEnt path distributions from several starts to one goal (:func:`soft_paths`)."""

    log_z: np.ndarray
    """(S,) float64 ``log Z(s₀) = −V(s₀)`` per start: ``-inf`` where the goal is unreachable,
    ``+inf`` for every start when the sum over walks diverges."""
    visits: np.ndarray
    """(S, R, C) float64 expected number of visits of each cell (the start and the goal: >= 1
    and exactly 1); 0 where the goal is unreachable, NaN when the sum diverges."""
    visitation: np.ndarray
    """(S, R, C) float64 expected visitation ``E[u(k)]``, metres (half-lengths of the steps that
    touch each cell); ``−∂ log Z(s₀)/∂C(k)``."""
    converged: bool
    """False when the sum over walks diverges (costs too low for it)."""


def _factorise(i: np.ndarray, j: np.ndarray, a: np.ndarray, n: int):
    """SuperLU of ``I − Ã`` (``Ã[i, j] = a``; cells on no step are identity rows) with diagonal
    pivots, or None when it is exactly singular (a divergent sum).

    ``I − Ã`` is a Z-matrix, and when the sum over walks converges an M-matrix: elimination
    without pivoting keeps every entry's sign (no cancellation), where partial pivoting, which
    swaps in the off-diagonal entries of magnitude 1 that ``Ã`` holds along the cheapest paths,
    loses accuracy on costs with many tied cheapest paths; diagonal pivots also keep the factors
    sparse (3x faster here than partial pivoting).
    """
    matrix = sp.identity(n, format="csc") - sp.csc_matrix((a, (i, j)), (n, n))
    try:
        return splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0)
    except RuntimeError:
        return None


def _passable(cost: np.ndarray) -> np.ndarray:
    return np.isfinite(cost) & (cost > 0)


def _check_cost(cost: np.ndarray) -> np.ndarray:
    cost = np.asarray(cost, dtype=np.float64)
    if cost.ndim != 2 or cost.size == 0:
        raise InputError(f"cost must be a non-empty 2-D (R, C) array, got shape {cost.shape}")
    if np.isnan(cost).any():
        raise InputError("cost holds NaN values")
    return cost


def soft_paths(
    cost: np.ndarray,
    goal: tuple[int, int] | np.ndarray,
    starts: np.ndarray,
    cell_size: float = 1.0,
) -> SoftPaths:
    """The MaxEnt path distribution to ``goal`` from each of ``starts`` (module docstring).

    Parameters
    ----------
    cost : (R, C) float
        Cost per metre; not finite or ``<= 0`` is impassable.
    goal : (row, col) int
        A passable cell inside the grid.
    starts : (S, 2) int
        Start cells inside the grid (one may be given as a pair).
    cell_size : float
        Metres per cell.

    Returns
    -------
    SoftPaths

    Examples
    --------
    Two cells of cost 1 a metre apart: the goal is absorbing, so the one walk is the step
    itself, of cost 1, and ``Z = e⁻¹``:

    >>> sp_ = soft_paths(np.ones((1, 2)), (0, 1), [(0, 0)])
    >>> round(float(sp_.log_z[0]), 12), sp_.visits[0].tolist()
    (-1.0, [[1.0, 1.0]])
    """
    cost = _check_cost(cost)
    h = check_cell_size(cell_size)
    cols = cost.shape[1]
    goal_rc = check_cells(np.asarray(goal)[None], "goal", cost.shape)[0]
    starts_rc = check_cells(np.atleast_2d(np.asarray(starts)), "starts", cost.shape)
    grid = _Grid(cost, h)
    return grid.soft(grid.goal_index(goal_rc), starts_rc[:, 0] * cols + starts_rc[:, 1])


class _Grid:
    """One cost map's steps, their costs, the Dijkstra graph and the step incidence, shared by the
    goals :func:`nll_and_gradient` solves for."""

    def __init__(self, cost: np.ndarray, h: float) -> None:
        self.shape = cost.shape
        rows, cols = cost.shape
        self.n = n = rows * cols
        self.passable = _passable(cost)
        self.src, self.dst, self.length = grid_steps(self.passable, h)
        flat = cost.ravel()
        self.w = self.length * 0.5 * (flat[self.src] + flat[self.dst])
        # Steps are symmetric, so Dijkstra from the goal over them gives the cost *to* the goal;
        # the goal's own out-steps cannot shorten a path to it.
        self.graph = sp.csr_matrix((self.w, (self.dst, self.src)), shape=(n, n))
        self.incidence = sp.csr_matrix(
            (
                np.ones(2 * len(self.src)),
                (np.concatenate([self.src, self.dst]), np.arange(2 * len(self.src))),
            ),
            shape=(n, 2 * len(self.src)),
        )

    def goal_index(self, goal_rc: np.ndarray) -> int:
        if not self.passable[goal_rc[0], goal_rc[1]]:
            raise InputError(f"goal {tuple(goal_rc.tolist())} is on an impassable cell")
        return int(goal_rc[0] * self.shape[1] + goal_rc[1])

    def soft(self, g: int, s0: np.ndarray) -> SoftPaths:
        """The distributions to flat goal ``g`` from flat starts ``s0`` (module docstring)."""
        n, (rows, cols), src, dst = self.n, self.shape, self.src, self.dst
        # φ(s): the cheapest cost from s to g.
        phi = dijkstra(self.graph, directed=True, indices=g)
        reach = np.isfinite(phi)
        on = reach[src] & reach[dst] & (src != g)  # the goal is absorbing
        a = np.zeros(len(src))
        a[on] = np.exp(np.minimum(-(self.w[on] + phi[dst[on]] - phi[src[on]]), 0.0))  # <= 1
        n_starts = len(s0)
        log_z = np.full(n_starts, -np.inf)
        visits = np.zeros((n_starts, n))
        visit = np.zeros((n_starts, n))
        lu = _factorise(src, dst, a, n)
        converged = lu is not None
        if converged:
            e_g = np.zeros(n)
            e_g[g] = 1.0
            z = lu.solve(e_g)  # 0 where the goal is unreachable
            converged = bool(np.isfinite(z).all() and z[reach].min() >= 1.0 - _CERTIFY)
        if not converged:
            shape = (n_starts, rows, cols)
            return SoftPaths(np.full(n_starts, np.inf), np.full(shape, np.nan),
                             np.full(shape, np.nan), False)  # fmt: skip
        live = np.flatnonzero(reach[s0])
        if live.size:
            rhs = np.zeros((n, live.size))
            rhs[s0[live], np.arange(live.size)] = 1.0
            wt = np.maximum(lu.solve(rhs, trans="T"), 0.0)  # (n, S'); rounding can dip below 0
            z0 = z[s0[live]]
            log_z[live] = -phi[s0[live]] + np.log(z0)
            visits[live] = (z[:, None] * wt / z0).T
            flow = wt[src] * (a * z[dst])[:, None] / z0  # (E, S')
            half = 0.5 * self.length[:, None] * flow
            visit[live] = (self.incidence @ np.concatenate([half, half])).T
        return SoftPaths(
            log_z, visits.reshape(n_starts, rows, cols), visit.reshape(n_starts, rows, cols), True
        )


def _demo_cost(cost: np.ndarray, cells: np.ndarray, h: float) -> tuple[np.ndarray, float]:
    """The demonstration cut at its first arrival at its goal, and its cost (inf if it enters
    an impassable cell or cuts a forbidden corner)."""
    goal = cells[-1]
    first = int(np.flatnonzero((cells == goal).all(axis=1))[0])
    cells = cells[: first + 1]
    total = path_cost(cost, cells, h)
    if np.isfinite(total) and len(cells) > 1:
        step = np.diff(cells, axis=0)
        diag = (step[:, 0] != 0) & (step[:, 1] != 0)
        a = cells[:-1][diag]
        s = step[diag]
        ok = _passable(cost)
        if not (ok[a[:, 0] + s[:, 0], a[:, 1]] & ok[a[:, 0], a[:, 1] + s[:, 1]]).all():
            total = float("inf")
    return cells, total


def nll_and_gradient(
    cost: np.ndarray,
    paths: Sequence[np.ndarray],
    cell_size: float = 1.0,
    gradient: bool = True,
) -> tuple[np.ndarray, np.ndarray | None]:
    """The NLL of each demonstrated path under the MaxEnt distribution of ``cost``, and the
    gradient of their sum with respect to the cell costs.

    Paths that share a goal share one factorisation (:func:`soft_paths`).

    Parameters
    ----------
    cost : (R, C) float
        Cost per metre.
    paths : sequence of (K_i, 2) int
        Grid paths (:func:`learch.planning.paths.check_path`), each from its start to its goal
        (its last cell), K_i >= 2.
    cell_size : float
        Metres per cell.
    gradient : bool
        Compute the gradient too (else None is returned for it).

    Returns
    -------
    nll : (N,) float64
        ``cost(ζ) + log Z(s₀)``, nats; ``inf`` for a path of probability 0 or when the sum over
        walks diverges.
    grad : (R, C) float64 or None
        ``Σ_i (u_i − E[u])``, metres; NaN when a sum diverges.

    Examples
    --------
    >>> nll, grad = nll_and_gradient(np.ones((1, 2)), [np.array([[0, 0], [0, 1]])])
    >>> round(float(nll[0]), 12), grad.round(12).tolist()
    (0.0, [[0.0, 0.0]])
    """
    cost = _check_cost(cost)
    h = check_cell_size(cell_size)
    groups: dict[tuple[int, int], list[int]] = {}
    cut: list[np.ndarray] = []
    nll = np.zeros(len(paths))
    for i, cells in enumerate(paths):
        cells = check_path(cells, cost.shape)
        if len(cells) < 2 or (cells[0] == cells[-1]).all():
            raise InputError(f"paths[{i}]: start and goal must be different cells")
        cells, nll[i] = _demo_cost(cost, cells, h)
        cut.append(cells)
        groups.setdefault((int(cells[-1, 0]), int(cells[-1, 1])), []).append(i)
    grad = np.zeros(cost.shape) if gradient else None
    grid = _Grid(cost, h)
    for goal, index in groups.items():
        starts = np.array([cut[i][0] for i in index])
        g = grid.goal_index(np.array(goal))
        soft = grid.soft(g, starts[:, 0] * cost.shape[1] + starts[:, 1])
        with np.errstate(invalid="ignore"):  # inf + -inf: no walk, and a path of probability 0
            nll[index] += soft.log_z
        if grad is not None:
            grad -= soft.visitation.sum(axis=0)
            for i in index:
                grad += visitation(cut[i], cost.shape, h)
    nll[np.isnan(nll)] = np.inf  # inf − inf: a path of probability 0 under a divergent sum
    return nll, grad


def path_nll(cost: np.ndarray, paths: Sequence[np.ndarray], cell_size: float = 1.0) -> np.ndarray:
    """The NLL of each path under the MaxEnt distribution of ``cost`` (nats, ``(N,)``), as
    :func:`nll_and_gradient` without the gradient; any cost map defines it, a LEARCH model's
    or a baseline's as well as a MaxEnt model's.

    Examples
    --------
    >>> path_nll(np.ones((1, 3)), [np.array([[0, 0], [0, 1], [0, 2]])]).round(4).tolist()
    [0.1454]
    """
    return nll_and_gradient(cost, paths, cell_size, gradient=False)[0]


# -- training ----------------------------------------------------------------------------------

STOP_REASONS = ("iterations", "early_stopping", "diverged")
"""Why :func:`train_maxent` stopped: the step cap, no validation progress, or steps that kept
making the sum over walks diverge."""
_MAX_HALVINGS = 12
_INITIAL_STEP_NATS = 3.0
"""The initial cost makes a straight step cost at least this many nats (see :func:`base_cost`)."""


def base_cost(cell_size: float) -> float:
    """The cost per metre a fresh MaxEnt model starts from (its ``C₀``): 1, as LEARCH's, or
    more on small cells, so that a straight step costs at least 3 nats and the sum over walks
    converges (8 neighbours of step cost ``c`` converge only for ``4 e^{−c} + 4 e^{−√2 c} < 1``,
    so ``c >= 1.7`` or so at least).

    >>> base_cost(4.0), base_cost(0.5)
    (1.0, 6.0)
    """
    return max(1.0, _INITIAL_STEP_NATS / check_cell_size(cell_size))


@dataclass(frozen=True)
class MaxEntLog:
    """One Adam step of :func:`train_maxent`, as passed to the progress callback and kept in the
    history."""

    iteration: int
    """The step t, from 1."""
    objective: float
    """Mean NLL of the step's training demonstrations under the parameters before the step,
    nats per demonstration."""
    val_nll: float | None
    """Mean NLL of the validation demonstrations after the step (nats per demonstration), on
    the steps that measure it; None on the others or without validation demonstrations."""
    learning_rate: float
    """Adam's learning rate of the step."""
    demos: int
    """Training demonstrations in the step's batch."""
    seconds: float
    """Wall time of the step, s."""

    def to_dict(self) -> dict:
        """A JSON-able dict."""
        return dict(self.__dict__)


def train_maxent(maps, demos, config=None, *, progress=None):
    """Learn a cost model by deep MaxEnt IRL (docs/formulation.md §8).

    The cost per metre is ``C(F) = C₀ · exp(R(N(F)))``: one MLP ``R`` (the layers of
    ``config.mlp``) over the features normalised by the :class:`~learch.terrain.features.Normalizer`
    fitted on all ``maps``, with ``C₀ =`` :func:`base_cost`. That is a
    :class:`~learch.learning.costmodel.CostModel` of the exponentiated rule with one term of step
    1, so it saves, loads, evaluates and plans as a LEARCH model does. Each Adam step (seeded,
    float64) lowers the mean NLL of a batch of training demonstrations; its gradient with
    respect to each cell's cost is :func:`nll_and_gradient`'s, backpropagated through ``exp`` and
    the MLP. A step whose parameters make the sum over walks diverge is undone and the learning
    rate halved. Every ``config.maxent.validate_every`` steps the mean NLL of the validation
    demonstrations (the split of :func:`learch.learning.train.train`: ``validation_fraction``,
    ``seed``) is measured, the starting parameters included; the model keeps the parameters of
    the best, and training stops after ``patience`` validations without a new best.

    Parameters
    ----------
    maps : sequence of learch.learning.train.FeatureMap
        Raw features of the worlds, all in ``config.features``, one cell size, slope coding
        ``config.slope_scale``.
    demos : sequence of learch.demonstrations.tracks.Demo
    config : TrainConfig, optional
        Its ``method`` is ignored; the MaxEnt settings are ``config.maxent``.
    progress : callable, optional
        Called as ``progress(log, config.maxent.steps)`` with a :class:`MaxEntLog` after every
        step.

    Returns
    -------
    CostModel
        ``training`` records the configuration, ``method: "maxent"``, the history (one
        :class:`MaxEntLog` dict per step), ``stop_reason`` (one of :data:`STOP_REASONS`),
        ``best_iteration`` (0: the starting parameters) and ``iterations_run``.
    """
    import copy
    import time

    import torch

    from learch.learning.config import TrainConfig
    from learch.learning.costmodel import LOG_COST_CLIP, CostModel
    from learch.learning.regressors import MLPRegressor
    from learch.learning.train import (
        _check_maps,
        _check_slope_scale,
        _split,
        _torch_threads,
        demo_cells,
    )
    from learch.terrain.features import Normalizer

    config = config or TrainConfig(method="maxent")
    settings = config.maxent
    by_id = _check_maps(list(maps), config.features)
    _check_slope_scale(list(by_id.values()), config)
    examples = []
    for i, (demo, cells) in enumerate(zip(demos, demo_cells(by_id, demos), strict=True)):
        if (cells[0] == cells[-1]).all():
            raise InputError(f"demonstration {i}: start and goal are the same cell")
        examples.append((demo.world_id, cells))
    normalizer = Normalizer.fit([m.features for m in by_id.values()], config.features)
    h = next(iter(by_id.values())).cell_size
    c0 = base_cost(h)
    val_mask = _split(len(examples), config)
    train_idx = np.flatnonzero(~val_mask)
    val = [examples[i] for i in np.flatnonzero(val_mask)]
    width = next(iter(by_id.values())).features.shape[2]
    seed = int(np.random.SeedSequence([config.seed, 0x3A7E]).generate_state(1)[0])
    rng = np.random.default_rng([config.seed, 0x3A7E, 1])
    batch = len(train_idx) if settings.batch is None else min(settings.batch, len(train_idx))

    with _torch_threads(config.torch_threads):
        mlp = MLPRegressor(width, "linear", "adam", config.mlp, seed)
        x = {
            w: torch.from_numpy(normalizer.apply(m.features).reshape(-1, width))
            for w, m in by_id.items()
        }

        def cost_map(w: str) -> torch.Tensor:
            score = mlp.net(x[w]).reshape(by_id[w].shape)
            return c0 * torch.exp(torch.clamp(score, -LOG_COST_CLIP, LOG_COST_CLIP))

        def mean_nll(items, grad: bool):
            """Mean NLL of ``items`` and, with ``grad``, its backward pass into the MLP."""
            groups: dict[str, list[np.ndarray]] = {}
            for w, cells in items:
                groups.setdefault(w, []).append(cells)
            total, pending = 0.0, []
            for w, paths in groups.items():
                with torch.set_grad_enabled(grad):
                    cost = cost_map(w)
                nll, g = nll_and_gradient(cost.detach().numpy(), paths, h, gradient=grad)
                total += float(nll.sum())
                if grad:
                    pending.append((cost, g))
            if not np.isfinite(total):
                return np.inf
            for cost, g in pending:
                (torch.from_numpy(g) * cost).sum().div(len(items)).backward()
            return total / len(items)

        def validate() -> float | None:
            if not val:
                return None
            with torch.no_grad():
                return mean_nll(val, False)

        lr = settings.learning_rate
        opt = torch.optim.Adam(mlp.net.parameters(), lr=lr)
        history: list[dict] = []
        best_score = validate()
        best_state, best_t = copy.deepcopy(mlp.state_dict()), 0
        stale, halvings, stop, order, t = 0, 0, None, [], 0
        undo = None  # the parameters and Adam's state before the last step
        while t < settings.steps:
            tic = time.perf_counter()
            if len(order) < batch:
                order = order + list(rng.permutation(train_idx))
            picked, order = order[:batch], order[batch:]
            items = [examples[i] for i in picked]
            before = (copy.deepcopy(mlp.state_dict()), copy.deepcopy(opt.state_dict()))
            opt.zero_grad()
            objective = mean_nll(items, True)
            if not np.isfinite(objective):
                if undo is None or halvings >= _MAX_HALVINGS:
                    stop = "diverged"
                    break
                # the previous step made the sum diverge: undo it and halve the learning rate
                mlp.net.load_state_dict(undo[0])
                opt.load_state_dict(copy.deepcopy(undo[1]))
                halvings += 1
                lr /= 2
                for group in opt.param_groups:
                    group["lr"] = lr
                log.info("MaxEnt step %d diverged; learning rate halved to %g", t, lr)
                continue
            opt.step()
            undo = before
            t += 1
            score = None
            if t % settings.validate_every == 0 or t == settings.steps:
                score = validate()
            entry = MaxEntLog(t, objective, score, lr, len(items), time.perf_counter() - tic)
            history.append(entry.to_dict())
            if progress is not None:
                progress(entry, settings.steps)
            if score is None:
                if not val:
                    best_state, best_t = copy.deepcopy(mlp.state_dict()), t
                continue
            if not np.isfinite(score):
                continue  # validated on a divergent sum: the next training step undoes it
            if (
                best_score is None
                or not np.isfinite(best_score)
                or (score < best_score - settings.min_improvement * abs(best_score))
            ):
                best_score, best_state, best_t, stale = score, copy.deepcopy(mlp.state_dict()), t, 0
            else:
                stale += 1
                if stale >= settings.patience:
                    stop = "early_stopping"
                    break
        if not val and undo is not None:
            # the last step was never scored: keep it only if its sum over walks converges
            with torch.no_grad():
                if not np.isfinite(mean_nll([examples[i] for i in train_idx], False)):
                    best_state, best_t = undo[0], best_t - 1
        mlp.load_state_dict(best_state)
    training = {
        "config": config.to_dict(),
        "method": "maxent",
        "history": history,
        "stop_reason": stop or "iterations",
        "best_iteration": best_t,
        "iterations_run": t,
        "best_val_nll": best_score if best_score is not None and np.isfinite(best_score) else None,
    }
    return CostModel(
        config.features,
        normalizer,
        "exponentiated",
        c0,
        [1.0],
        [mlp],
        h,
        training,
        slope_scale=config.slope_scale,
    )
