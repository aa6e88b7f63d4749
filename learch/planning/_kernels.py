"""Compiled kernels of the grid planner: an 8-connected Dijkstra / A* on a 4-ary indexed heap.

Private to :mod:`learch.planning.planner`, which validates every input before calling in here.

Layout: the search runs on the cost grid framed by a border of impassable cells, an
``(R + 2, C + 2)`` grid seen as ``(R + 2) * (C + 2)`` nodes, node ``p = (r + 1) * (C + 2) + c + 1``
for the cell ``(r, c)``. The frame lets a step go to ``p + offset`` without a bounds check, and
:func:`framed_cost` writes every impassable cell (not finite or ``<= 0``; NaN fails that test
too) as ``inf``, so one comparison ``new cost < dist`` rejects the frame, impassable cells and
settled cells at once. Per query the kernels use, for ``N = (R + 2) * (C + 2)`` nodes:

- ``node`` float64 (N, 2): column 0 the (augmented) cost, ``inf`` where impassable, column 1
  the best known cost from the start (side by side, so one cache line serves both);
- ``pos`` int32 (N): the node's slot in the heap, ``-1`` never reached, ``-2`` settled;
- ``came`` int8 (N): the direction (0-7) of the step that reached the node;
- ``heap_key`` float64 (N) and ``heap_node`` int32 (N): the 4-ary min-heap of the open set.

That is 33 bytes per node (about 132 MiB at 2048 x 2048); the heap arrays are only touched as
far as the open set grows. The heap pops in exactly the order of the unframed kernel of earlier
versions (same keys, same sift rules), so the paths, ties included, are the same. Every kernel
is ``nogil``, so threads of :func:`learch.planning.planner.plan_many` plan queries on both cores
at once, and ``cache=True`` keeps the machine code on disk so a second process does not compile
again.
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
def framed_cost(cost, loss, has_loss, margin, eps, out):
    """Write the (augmented) cost inside a frame of impassable cells into ``out``.

    Parameters
    ----------
    cost : (R, C) float64
    loss : (R, C) float64, read only when ``has_loss``
    has_loss : bool
    margin, eps : float
        Passable cells get ``max(cost - margin * loss, eps)`` when ``has_loss``.
    out : ((R + 2) * (C + 2), 2) float64
        Column 0 is filled with the framed grid, ``inf`` on the frame and on impassable cells;
        column 1 is left as it is.

    Returns
    -------
    lowest : float
        The smallest passable (augmented) cost, ``inf`` when no cell is passable.
    all_passable : bool
        Whether every cell is passable (then no diagonal step can pass an impassable cell).
    """
    rows, cols = cost.shape
    width = cols + 2
    out[:width, 0] = np.inf
    out[(rows + 1) * width :, 0] = np.inf
    lowest = np.inf
    every = True
    for r in range(rows):
        base = (r + 1) * width
        out[base, 0] = np.inf
        out[base + width - 1, 0] = np.inf
        for c in range(cols):
            v = cost[r, c]
            if v > 0.0 and v < np.inf:
                if has_loss:
                    v = max(v - margin * loss[r, c], eps)
                if v < lowest:
                    lowest = v
            else:
                v = np.inf
                every = False
            out[base + 1 + c, 0] = v
    return lowest, every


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
    node, width, cut_corners, start, goal, cell_size, h_weight, marks, pos, came, hk, hn,
):  # fmt: skip
    """One Dijkstra (``h_weight == 0``) or A* query on the framed grid; the goal's cost (inf: none).

    ``start`` and ``goal`` are framed node indices; a ``goal`` of -1 settles every node the
    start reaches (``node[:, 1]`` then holds their costs). Without ``cut_corners`` a diagonal
    step is taken only when both cells beside it (the two straight neighbours it passes between)
    are passable.

    ``marks`` ``(N, K)`` holds the costs from ``K`` landmarks to every node (``K`` may be 0).
    With ``K > 0`` the A* heuristic is the larger of the octile bound and the landmarks' bound
    ``max_i |marks[goal, i] - marks[v, i]|`` (the triangle inequality on a symmetric graph), both
    consistent, so the result stays optimal.

    A settled node is tested only once a step offers it a lower cost than its own, which with
    exact arithmetic never happens (Dijkstra, and A* with a consistent heuristic). In floating
    point it does, by an ulp, where equally long paths sum their steps in another order (on
    uniform costs, everywhere); such offers are refused, as the unframed kernel refused every
    step into a settled node, so ties are broken exactly as before.
    """
    offset = np.empty(8, dtype=np.int64)
    step_len = np.empty(8, dtype=np.float64)
    for k in range(8):
        offset[k] = DROW[k] * width + DCOL[k]
        diag = DROW[k] != 0 and DCOL[k] != 0
        step_len[k] = 0.5 * cell_size * (SQRT2 if diag else 1.0)
    goal_r = goal // width
    goal_c = goal - goal_r * width
    n_marks = marks.shape[1] if goal >= 0 else 0
    goal_marks = marks[goal] if n_marks > 0 else marks[0]
    # Row of a node by a float multiply and one correction: no integer division per pop.
    inv_width = 1.0 / width
    use_h = h_weight > 0.0
    node[:, 1] = np.inf
    pos[:] = -1
    node[start, 1] = 0.0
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
            return node[u, 1]
        du = node[u, 1]
        cu = node[u, 0]
        ur = np.int64(u * inv_width)
        if ur * width > u:
            ur -= 1
        elif (ur + 1) * width <= u:
            ur += 1
        uc = u - ur * width
        for k in range(8):
            v = u + offset[k]
            cv = node[v, 0]
            if (
                not cut_corners
                and DROW[k] != 0
                and DCOL[k] != 0
                and (node[u + DCOL[k], 0] == np.inf or node[u + DROW[k] * width, 0] == np.inf)
            ):
                continue
            nd = du + step_len[k] * (cu + cv)
            if nd < node[v, 1]:
                pv = pos[v]
                if pv == -2:
                    continue  # settled: rounding may offer it a lower cost, never a better path
                node[v, 1] = nd
                came[v] = k
                key = nd
                if use_h:
                    dr = abs(ur + DROW[k] - goal_r)
                    dc = abs(uc + DCOL[k] - goal_c)
                    lo = min(dr, dc)
                    h_v = h_weight * ((max(dr, dc) - lo) + SQRT2 * lo)
                    if n_marks > 0:
                        # NaN (a landmark that reaches neither) never wins the comparison.
                        for i in range(n_marks):
                            bound = abs(goal_marks[i] - marks[v, i])
                            if bound > h_v:
                                h_v = bound
                    key = nd + h_v
                if pv < 0:
                    size += 1
                    _sift_up(hk, hn, pos, size - 1, key, v)
                else:
                    _sift_up(hk, hn, pos, pv, key, v)
    return np.inf


@njit(cache=True, nogil=True)
def landmark_costs(cost, loss, has_loss, margin, eps, cut_corners, first, n_marks, cell_size):
    """The costs from ``n_marks`` landmarks to every node of the framed grid, for A* (ALT).

    Landmarks are picked farthest first: the first is the node farthest from ``first`` (a flat
    cell index, passable), each next one the node farthest from the landmarks so far; only
    nodes that ``first`` reaches are candidates, so every landmark serves ``first``'s component.

    Returns
    -------
    marks : ((R + 2) * (C + 2), n_marks) float64
        ``marks[p, i]``: the cost from landmark ``i`` to framed node ``p``, inf where it does not
        reach; a column of inf where fewer distinct landmarks exist.
    """
    rows, cols = cost.shape
    width = cols + 2
    n_nodes = (rows + 2) * width
    node = np.empty((n_nodes, 2), dtype=np.float64)
    pos = np.empty(n_nodes, dtype=np.int32)
    came = np.zeros(n_nodes, dtype=np.int8)
    hk = np.empty(n_nodes, dtype=np.float64)
    hn = np.empty(n_nodes, dtype=np.int32)
    marks = np.full((n_nodes, n_marks), np.inf)
    none = np.empty((n_nodes, 0), dtype=np.float64)
    _, every = framed_cost(cost, loss, has_loss, margin, eps, node)
    cut = cut_corners or every
    source = (first // cols + 1) * width + first % cols + 1
    _search(node, width, cut, source, -1, cell_size, 0.0, none, pos, came, hk, hn)
    far = node[:, 1].copy()
    for i in range(n_marks):
        pick = -1
        best = -1.0
        for p in range(n_nodes):
            d = far[p]
            if d < np.inf and d > best:
                best = d
                pick = p
        if pick < 0 or (i > 0 and best == 0.0):
            break
        _search(node, width, cut, pick, -1, cell_size, 0.0, none, pos, came, hk, hn)
        for p in range(n_nodes):
            d = node[p, 1]
            marks[p, i] = d
            if i == 0 or d < far[p]:
                far[p] = d
    return marks


@njit(cache=True, nogil=True)
def plan_batch(
    cost, loss, loss_per_query, has_loss, margin, eps, cut_corners, starts, goals, cell_size,
    heuristic, marks,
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
    marks : (M, K) float64
        :func:`landmark_costs` of the same (augmented) cost for an A* with landmarks, or a
        ``(1, 0)`` array for none.

    Returns
    -------
    totals : (N,) float64, inf where no path exists
    status : (N,) int8, STATUS_OK or STATUS_NO_PATH
    nodes : (M,) int64 flat node indices of every path, start to goal, concatenated
    offsets : (N + 1,) int64, path q is ``nodes[offsets[q]:offsets[q + 1]]``
    """
    rows, cols = cost.shape
    width = cols + 2
    n_nodes = (rows + 2) * width
    nq = starts.size
    node = np.empty((n_nodes, 2), dtype=np.float64)
    pos = np.empty(n_nodes, dtype=np.int32)
    came = np.zeros(n_nodes, dtype=np.int8)
    hk = np.empty(n_nodes, dtype=np.float64)
    hn = np.empty(n_nodes, dtype=np.int32)
    offset = DROW * width + DCOL
    totals = np.full(nq, np.inf)
    status = np.zeros(nq, dtype=np.int8)
    offsets = np.zeros(nq + 1, dtype=np.int64)
    nodes = np.empty(max(64, 4 * (rows + cols)), dtype=np.int64)
    used = 0
    h_w = 0.0
    every = False
    for q in range(nq):
        li = q if loss_per_query else 0
        if q == 0 or loss_per_query:
            lowest, every = framed_cost(cost, loss[li], has_loss, margin, eps, node)
            h_w = lowest * cell_size if heuristic and lowest < np.inf else 0.0
        # Where nothing is impassable the corner rule never bites: skip its checks.
        s = (starts[q] // cols + 1) * width + starts[q] % cols + 1
        g = (goals[q] // cols + 1) * width + goals[q] % cols + 1
        total = _search(
            node, width, cut_corners or every, s, g, cell_size, h_w, marks, pos, came, hk, hn
        )
        if total == np.inf:
            status[q] = STATUS_NO_PATH
            offsets[q + 1] = used
            continue
        totals[q] = total
        length = 1
        v = g
        while v != s:
            v -= offset[came[v]]
            length += 1
        if used + length > nodes.size:
            grown = np.empty(max(2 * nodes.size, used + length), dtype=np.int64)
            grown[:used] = nodes[:used]
            nodes = grown
        v = g
        for j in range(used + length - 1, used - 1, -1):
            r = v // width
            nodes[j] = (r - 1) * cols + (v - r * width - 1)
            if j > used:
                v -= offset[came[v]]
        used += length
        offsets[q + 1] = used
    return totals, status, nodes[:used].copy(), offsets
