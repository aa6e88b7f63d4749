"""Compiled kernels of the grid planner: an 8-connected Dijkstra / A* on a 4-ary indexed heap.

Private to :mod:`learch.planning.planner`, which validates every input before calling in here.

Layout: the cost grid is a C-contiguous ``(R, C)`` float64 array seen as ``R * C`` nodes, node
``i = r * C + c``. A cell is passable when its cost is finite and > 0 (NaN fails that test too).
Per query the kernels use, for ``N = R * C`` nodes:

- ``dist`` float64 (N): the best known cost from the start;
- ``pos`` int32 (N): the node's slot in the heap, ``-1`` never reached, ``-2`` settled;
- ``came`` int8 (N): the direction (0-7) of the step that reached the node;
- ``heap_key`` float64 (N) and ``heap_node`` int32 (N): the 4-ary min-heap of the open set.

That is 25 bytes per cell (about 100 MiB at 2048 x 2048); the heap arrays are only touched as far
as the open set grows. Every kernel is ``nogil``, so threads of
:func:`learch.planning.planner.plan_many`
plan queries on both cores at once, and ``cache=True`` keeps the machine code on disk so a second
process does not compile again.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# The 8 neighbour steps (d_row, d_col); index k is the "came" direction code.
DROW = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
DCOL = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)
SQRT2 = np.sqrt(2.0)

STATUS_OK = 0
STATUS_NO_PATH = 1


@njit(cache=True, nogil=True)
def min_passable(cost, loss, has_loss, margin, eps):
    """Smallest (augmented) cost of a passable cell, ``inf`` when there is none."""
    flat = cost.ravel()
    flat_loss = loss.ravel()
    best = np.inf
    for i in range(flat.size):
        v = flat[i]
        if v > 0.0 and v < np.inf:
            if has_loss:
                v = max(v - margin * flat_loss[i], eps)
            if v < best:
                best = v
    return best


@njit(cache=True, nogil=True)
def all_passable(cost: np.ndarray) -> bool:
    """Whether every cell is passable (then no diagonal step can pass an impassable cell)."""
    flat = cost.ravel()
    for i in range(flat.size):
        v = flat[i]
        if not (v > 0.0 and v < np.inf):
            return False
    return True


@njit(cache=True, nogil=True, inline="always")
def _sift_up(heap_key, heap_node, pos, k, key, node):
    while k > 0:
        parent = (k - 1) >> 2
        pk = heap_key[parent]
        if pk <= key:
            break
        pn = heap_node[parent]
        heap_key[k] = pk
        heap_node[k] = pn
        pos[pn] = k
        k = parent
    heap_key[k] = key
    heap_node[k] = node
    pos[node] = k


@njit(cache=True, nogil=True, inline="always")
def _sift_down(heap_key, heap_node, pos, size, key, node):
    k = 0
    while True:
        first = 4 * k + 1
        if first >= size:
            break
        best = first
        best_key = heap_key[first]
        last = min(first + 4, size)
        for j in range(first + 1, last):
            kj = heap_key[j]
            if kj < best_key:
                best = j
                best_key = kj
        if best_key >= key:
            break
        bn = heap_node[best]
        heap_key[k] = best_key
        heap_node[k] = bn
        pos[bn] = k
        k = best
    heap_key[k] = key
    heap_node[k] = node
    pos[node] = k


@njit(cache=True, nogil=True)
def _search(
    cost, loss, has_loss, margin, eps, cut_corners, start, goal, cell_size, h_weight,
    dist, pos, came, hk, hn,
):  # fmt: skip
    """One Dijkstra (``h_weight == 0``) or A* query; returns the goal's cost (inf: no path).

    Without ``cut_corners`` a diagonal step is taken only when both cells beside it (the two
    straight neighbours it passes between) are passable.
    """
    rows, cols = cost.shape
    flat_cost = cost.ravel()
    flat_loss = loss.ravel()
    dist[:] = np.inf
    pos[:] = -1
    step_len = np.empty(8, dtype=np.float64)
    for k in range(8):
        diag = DROW[k] != 0 and DCOL[k] != 0
        step_len[k] = 0.5 * cell_size * (SQRT2 if diag else 1.0)
    goal_r = goal // cols
    goal_c = goal - goal_r * cols
    dist[start] = 0.0
    size = 1
    hk[0] = 0.0
    hn[0] = start
    pos[start] = 0
    while size > 0:
        u = hn[0]
        size -= 1
        if size > 0:
            _sift_down(hk, hn, pos, size, hk[size], hn[size])
        pos[u] = -2
        if u == goal:
            return dist[u]
        du = dist[u]
        cu = flat_cost[u]
        if has_loss:
            cu = max(cu - margin * flat_loss[u], eps)
        ur = u // cols
        uc = u - ur * cols
        for k in range(8):
            vr = ur + DROW[k]
            vc = uc + DCOL[k]
            if vr < 0 or vr >= rows or vc < 0 or vc >= cols:
                continue
            v = vr * cols + vc
            pv = pos[v]
            if pv == -2:
                continue
            cv = flat_cost[v]
            if not (cv > 0.0 and cv < np.inf):
                continue
            if not cut_corners and DROW[k] != 0 and DCOL[k] != 0:
                side_a = flat_cost[vr * cols + uc]
                side_b = flat_cost[ur * cols + vc]
                if not (side_a > 0.0 and side_a < np.inf and side_b > 0.0 and side_b < np.inf):
                    continue
            if has_loss:
                cv = max(cv - margin * flat_loss[v], eps)
            nd = du + step_len[k] * (cu + cv)
            if nd < dist[v]:
                dist[v] = nd
                came[v] = k
                key = nd
                if h_weight > 0.0:
                    dr = abs(vr - goal_r)
                    dc = abs(vc - goal_c)
                    lo = min(dr, dc)
                    key = nd + h_weight * ((max(dr, dc) - lo) + SQRT2 * lo)
                if pv == -1:
                    size += 1
                    _sift_up(hk, hn, pos, size - 1, key, v)
                else:
                    _sift_up(hk, hn, pos, pv, key, v)
    return np.inf


@njit(cache=True, nogil=True)
def plan_batch(
    cost, loss, loss_per_query, has_loss, margin, eps, cut_corners, starts, goals, cell_size,
    heuristic,
):  # fmt: skip
    """Plan ``len(starts)`` queries on one cost grid, reusing one workspace.

    Parameters
    ----------
    cost : (R, C) float64, C-contiguous
    loss : (L, R, C) float64, C-contiguous; ``L`` is 1 or the number of queries
    loss_per_query, has_loss : bool
    margin, eps : float
        Augmented cost ``max(cost - margin * loss, eps)`` on passable cells when ``has_loss``.
    cut_corners : bool
        Allow diagonal steps past an impassable straight neighbour.
    starts, goals : (N,) int64 flat node indices
    cell_size : float
    heuristic : bool
        A* with the octile distance times the least passable (augmented) cost times
        ``cell_size``, else Dijkstra.

    Returns
    -------
    totals : (N,) float64, inf where no path exists
    status : (N,) int8, STATUS_OK or STATUS_NO_PATH
    nodes : (M,) int64 flat node indices of every path, start to goal, concatenated
    offsets : (N + 1,) int64, path q is ``nodes[offsets[q]:offsets[q + 1]]``
    """
    n_nodes = cost.size
    cols = cost.shape[1]
    nq = starts.size
    dist = np.empty(n_nodes, dtype=np.float64)
    pos = np.empty(n_nodes, dtype=np.int32)
    came = np.zeros(n_nodes, dtype=np.int8)
    hk = np.empty(n_nodes, dtype=np.float64)
    hn = np.empty(n_nodes, dtype=np.int32)
    totals = np.full(nq, np.inf)
    status = np.zeros(nq, dtype=np.int8)
    offsets = np.zeros(nq + 1, dtype=np.int64)
    nodes = np.empty(max(64, 4 * (cost.shape[0] + cols)), dtype=np.int64)
    used = 0
    h_w = 0.0
    # Where nothing is impassable the corner rule never bites: skip its checks.
    cut_corners = cut_corners or all_passable(cost)
    for q in range(nq):
        li = q if loss_per_query else 0
        if heuristic and (q == 0 or loss_per_query):
            lowest = min_passable(cost, loss[li], has_loss, margin, eps)
            h_w = lowest * cell_size if lowest < np.inf else 0.0
        total = _search(
            cost, loss[li], has_loss, margin, eps, cut_corners, starts[q], goals[q], cell_size, h_w,
            dist, pos, came, hk, hn,
        )  # fmt: skip
        if total == np.inf:
            status[q] = STATUS_NO_PATH
            offsets[q + 1] = used
            continue
        totals[q] = total
        length = 1
        v = goals[q]
        while v != starts[q]:
            k = came[v]
            v -= DROW[k] * cols + DCOL[k]
            length += 1
        if used + length > nodes.size:
            grown = np.empty(max(2 * nodes.size, used + length), dtype=np.int64)
            grown[:used] = nodes[:used]
            nodes = grown
        v = goals[q]
        for j in range(used + length - 1, used - 1, -1):
            nodes[j] = v
            if j > used:
                k = came[v]
                v -= DROW[k] * cols + DCOL[k]
        used += length
        offsets[q + 1] = used
    return totals, status, nodes[:used].copy(), offsets
