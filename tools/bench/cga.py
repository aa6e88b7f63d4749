"""Benchmark of ``cga`` against kingdon and clifford, side by side in one process.

Workloads, at N = 1e3, 1e5 and 1e6 items (``--quick``: 1e3 and 1e4):

- **vector gp**: the geometric product of two vectors. cga: ``cga.graded.vector_gp`` on
  ``(N, 5)`` arrays (scalar + bivector out); kingdon 3: ``x * y`` of ``alg.vector`` with
  ``(5, N)`` array coefficients (its generated code returns the same 11 coefficients).
- **4-point outer product**: x1 ∧ x2 ∧ x3 ∧ x4 of conformal points. cga:
  ``cga.graded.wedge``; kingdon: ``x1 ^ x2 ^ x3 ^ x4``.
  For these two, kingdon is also timed on the very ``(N, 5)`` arrays cga reads (``alg.vector``
  of their transposed views, so its rows are strided): the like-for-like layout; for the
  embedding, on the columns of cga's ``(N, 3)`` input.
- **embedding**: x -> x + ½|x|² e∞ + e0. cga: ``cga.graded.embed`` (``(N, 3)`` -> ``(N, 5)``);
  kingdon: its expression ``x + 0.5 * (x | x) * einf + e0`` on vector arrays, and the
  hand-written alternative ``alg.vector([x1, x2, x3, q - ½, q + ½])``; the faster counts.
- **cga.up** (``(N, 3)`` -> ``(N, 32)``, input checked for NaN/inf) against the same kingdon
  embeddings (kingdon's result is its vector of 5 coefficient arrays).
- **cga.sphere_through** of four ``(N, 3)`` point sets (``(N, 32)`` out). kingdon: the
  hand-written embedding of each set's component columns, then ``(x1 ^ x2 ^ x3 ^ x4).dual()``
  (kingdon's polarity, x I⁻¹, equals ``cga.dual``); on views of the same ``(N, 3)`` arrays as
  the like-for-like layout. clifford: its embedding, ``omt`` chain and the product with I⁻¹.
- **fit**: 1e5 cells x 16 points, ``cga.fit_sphere`` and ``cga.fit_plane`` (``--quick``: 1e4).
  kingdon has no fitting routine. clifford's ``tools.g3c.object_fitting.val_fit_sphere`` (its
  ``fit_sphere`` wrapper does not compile under numba 0.68) runs one cell at a time on 200
  cells; the JSON records its throughput and its largest relative difference from ours
  (centre and radius) on 20 cells.

cga's kernels are compiled by numba on first use (``cache=True``: later processes load them from
disk); every workload is called once before timing. No library runs more than one thread.

The exact dense ``cga.gp`` (``(N, 32)`` out) is timed too, at N <= 1e5; and, at the larger
sizes, how much of ``graded.embed`` and ``cga.up`` is their kernel and how much the fresh memory
they return (``fresh_memory_breakdown`` in the JSON). After the main
pass, the cga and kingdon workloads run again with glibc told to serve large arrays from its
reused heap (``mallopt``), which removes the page faults of fresh >32 MiB results (see
``heap_for_large_arrays``); those rows are marked ``[heap]``.
clifford runs its numba kernels (``layout.gmt_func``/``omt_func``) in a per-item loop over a
sample of at most 2000 items; its time is extrapolated per item (it is far slower).

Timings are the best of several rounds in which cga and kingdon run in turn (interleaved, so
load changes on a shared machine hit both alike); BLAS/OpenMP threads are pinned to 1, so every
library runs on one core. Run: ``python tools/bench/cga.py [--quick] [--out PATH]``; it prints the
ratios and writes JSON (default ``tools/bench/results/cga.json``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

# This script is named cga.py: drop its own folder from the path, or it would shadow the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import ctypes
import ctypes.util
import platform
import time
from collections.abc import Callable
from importlib.metadata import version

import numpy as np

import cga
from cga import graded
from learch.fileio import write_json

HERE = Path(__file__).resolve().parent
CLIFFORD_SAMPLE = 2000


def best_times(fns: list[Callable[[], object]], budget_s: float = 2.0) -> list[float]:
    """Best wall time of each of ``fns``, timed in turn round after round (interleaved, so a
    change of load on the shared machine hits all of them alike) for about ``budget_s``."""
    for fn in fns:
        fn()  # warm-up (and any code generation)
    best = [float("inf")] * len(fns)
    start, rounds = time.perf_counter(), 0
    while rounds < 3 or (time.perf_counter() - start < budget_s and rounds < 50):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
        rounds += 1
    return best


def per_item_time(fn: Callable[[int], object], n: int, loops: int = 3) -> float:
    """Seconds per item of a per-item loop ``fn(i)`` over ``min(n, CLIFFORD_SAMPLE)`` items
    (best of ``loops`` loops)."""
    m = min(n, CLIFFORD_SAMPLE)
    fn(0)
    best = float("inf")
    for _ in range(loops):
        t0 = time.perf_counter()
        for i in range(m):
            fn(i)
        best = min(best, (time.perf_counter() - t0) / m)
    return best


def make_kingdon():
    from kingdon import Algebra

    alg = Algebra(4, 1)
    einf = alg.vector([0.0, 0.0, 0.0, 1.0, 1.0])
    e0 = alg.vector([0.0, 0.0, 0.0, -0.5, 0.5])
    return alg, einf, e0


def make_clifford():
    import clifford

    layout, _ = clifford.Cl(4, 1)
    einf = np.zeros(32)
    e0 = np.zeros(32)
    einf[[4, 5]] = 1.0  # clifford's Cl(4, 1) stores blades in the same order as cga
    e0[[4, 5]] = -0.5, 0.5
    if list(layout.names[:6]) != ["", "e1", "e2", "e3", "e4", "e5"]:
        raise RuntimeError(f"unexpected clifford blade order {layout.names[:6]}")
    return layout, einf, e0


def heap_for_large_arrays() -> bool:
    """Serve every allocation from the reused malloc heap (glibc), never from a fresh mmap.

    glibc maps arrays above 32 MiB (e.g. a (1e6, 10) float64 result) freshly on every call,
    and their first-touch page faults cost about 0.4 ms per MiB in this VM. kingdon's separate
    (N,) coefficient arrays stay below that size and are already recycled.
    """
    m_trim_threshold, m_mmap_max = -1, -4
    try:
        mallopt = ctypes.CDLL(ctypes.util.find_library("c")).mallopt
    except (OSError, AttributeError, TypeError):  # not glibc: skip the [heap] pass
        return False
    return bool(mallopt(m_mmap_max, 0) and mallopt(m_trim_threshold, 2**31 - 1))


def bench_products(
    n: int, rng: np.random.Generator, kg, cl, with_clifford: bool = True
) -> list[dict]:
    alg, einf_k, e0_k = kg
    layout, einf_c, e0_c = cl
    pts = rng.uniform(-10, 10, (4, n, 3))
    vecs = graded.embed(pts)  # (4, N, 5)
    kvecs = [alg.vector(np.ascontiguousarray(v.T)) for v in vecs]
    kviews = [alg.vector(v.T) for v in vecs]  # the same (N, 5) arrays cga reads, as views
    full = graded.to_multivector(vecs, 1)  # (4, N, 32)
    m = min(n, CLIFFORD_SAMPLE)
    cfull = [np.ascontiguousarray(f[:m]) for f in full]
    gmt, omt = layout.gmt_func, layout.omt_func
    rows = []

    def row(name, ours, kingdon=None, clifford=None, same_layout=None):
        kingdon = kingdon or []
        extra = [same_layout] if same_layout is not None else []
        times = best_times([ours, *kingdon, *extra])
        t_ours = times[0]
        entry = {"workload": name, "n": n, "cga_per_s": n / t_ours}
        if kingdon:
            t_k = min(times[1 : 1 + len(kingdon)])
            entry["kingdon_per_s"] = n / t_k
            entry["ratio_vs_kingdon"] = t_k / t_ours
        if extra:
            entry["kingdon_same_layout_per_s"] = n / times[-1]
            entry["ratio_vs_kingdon_same_layout"] = times[-1] / t_ours
        if clifford is not None and with_clifford:
            t_c = per_item_time(clifford, n)
            entry["clifford_per_s"] = 1.0 / t_c
            entry["ratio_vs_clifford"] = t_c * n / t_ours
        rows.append(entry)

    row(
        "vector gp",
        lambda: graded.vector_gp(vecs[0], vecs[1]),
        [lambda: kvecs[0] * kvecs[1]],
        lambda i: gmt(cfull[0][i], cfull[1][i]),
        lambda: kviews[0] * kviews[1],
    )
    row(
        "4-point outer product",
        lambda: graded.wedge(vecs[0], vecs[1], vecs[2], vecs[3]),
        [lambda: kvecs[0] ^ kvecs[1] ^ kvecs[2] ^ kvecs[3]],
        lambda i: omt(omt(omt(cfull[0][i], cfull[1][i]), cfull[2][i]), cfull[3][i]),
        lambda: kviews[0] ^ kviews[1] ^ kviews[2] ^ kviews[3],
    )
    comps = [np.ascontiguousarray(pts[0][:, j]) for j in range(3)]

    def kingdon_up_expression():
        x = alg.vector(e1=comps[0], e2=comps[1], e3=comps[2])
        return x + 0.5 * (x | x) * einf_k + e0_k

    def kingdon_up_by_hand():
        q = 0.5 * (comps[0] ** 2 + comps[1] ** 2 + comps[2] ** 2)
        return alg.vector([comps[0], comps[1], comps[2], q - 0.5, q + 0.5])

    views = [pts[0][:, j] for j in range(3)]  # the (N, 3) array cga reads, as column views

    def kingdon_up_by_hand_on_views():
        q = 0.5 * (views[0] ** 2 + views[1] ** 2 + views[2] ** 2)
        return alg.vector([views[0], views[1], views[2], q - 0.5, q + 0.5])

    cx = [np.concatenate([[0.0], p, np.zeros(28)]) for p in pts[0][:m]]
    row(
        "embedding",
        lambda: graded.embed(pts[0]),
        [kingdon_up_expression, kingdon_up_by_hand],
        lambda i: cx[i] + e0_c + 0.5 * gmt(gmt(cx[i], cx[i]), einf_c),
        kingdon_up_by_hand_on_views,
    )
    # The full-multivector public API: (N, 32) out, inputs checked for NaN/inf.
    row(
        "cga.up",
        lambda: cga.up(pts[0]),
        [kingdon_up_expression, kingdon_up_by_hand],
        lambda i: cx[i] + e0_c + 0.5 * gmt(gmt(cx[i], cx[i]), einf_c),
        kingdon_up_by_hand_on_views,
    )
    columns = [[np.ascontiguousarray(p[:, j]) for j in range(3)] for p in pts]

    def kingdon_points(cols):
        q = 0.5 * (cols[0] ** 2 + cols[1] ** 2 + cols[2] ** 2)
        return alg.vector([cols[0], cols[1], cols[2], q - 0.5, q + 0.5])

    def kingdon_sphere_through():
        x = [kingdon_points(c) for c in columns]
        return (x[0] ^ x[1] ^ x[2] ^ x[3]).dual()  # polarity: x I^-1, as cga.dual

    def kingdon_sphere_through_on_views():
        x = [kingdon_points([p[:, j] for j in range(3)]) for p in pts]
        return (x[0] ^ x[1] ^ x[2] ^ x[3]).dual()

    cps = [[np.concatenate([[0.0], q, np.zeros(28)]) for q in p[:m]] for p in pts]
    pseudo_inv = -np.eye(32)[31]  # I^-1 = -I

    def clifford_sphere_through(i):
        xs = [c[i] + e0_c + 0.5 * gmt(gmt(c[i], c[i]), einf_c) for c in cps]
        return gmt(omt(omt(omt(xs[0], xs[1]), xs[2]), xs[3]), pseudo_inv)

    row(
        "cga.sphere_through",
        lambda: cga.sphere_through(pts[0], pts[1], pts[2], pts[3]),
        [kingdon_sphere_through],
        clifford_sphere_through,
        kingdon_sphere_through_on_views,
    )
    # The exact dense product, for reference (1024 terms, (N, 32) out).
    if n <= 100_000 and with_clifford:
        row(
            "cga.gp full 32-blade",
            lambda: cga.gp(full[0], full[1]),
            None,
            lambda i: gmt(cfull[0][i], cfull[1][i]),
        )
    return rows


def bench_fresh_memory(n: int, rng: np.random.Generator) -> dict:
    """Where the time of ``graded.embed`` and ``cga.up`` goes at ``n`` points: the public call,
    its kernel alone writing into an output that was already touched, and (for ``up``) the
    ``np.zeros`` of its component-major buffer alone. Seconds, best of interleaved rounds."""
    from cga import _kernels

    pts = rng.uniform(-10, 10, (n, 3))
    touched = np.ones((n, 5))
    rows = np.ones((32, n))[1:6].T
    names = ("embed", "embed kernel, touched output", "up", "up kernel, touched rows", "zeros")
    times = best_times(
        [
            lambda: graded.embed(pts),
            lambda: _kernels.embed(pts, touched),
            lambda: cga.up(pts),
            lambda: _kernels.embed(pts, rows),
            lambda: np.zeros((32, n)),
        ]
    )
    return {"n": n, **{f"{k}_s": t for k, t in zip(names, times, strict=True)}}


def bench_fits(cells: int, rng: np.random.Generator) -> list[dict]:
    pts = rng.normal(0, 1, (cells, 16, 3))
    rows = []
    for name, fn in (("fit_sphere", cga.fit_sphere), ("fit_plane", cga.fit_plane)):
        (t,) = best_times([lambda fn=fn: fn(pts)], budget_s=3.0)
        rows.append(
            {
                "workload": f"fit {cells} cells x 16 points: {name}",
                "n": cells,
                "cga_per_s": cells / t,
                "target_per_s": 1e5,
            }
        )
    try:
        from clifford.tools.g3c.object_fitting import val_fit_sphere

        sample = pts[:20]
        ours = cga.sphere_params(cga.fit_sphere(sample))
        cpts = np.zeros((*sample.shape[:-1], 32))
        cpts[..., 1:6] = graded.embed(sample)
        theirs = cga.sphere_params(cga.dual(np.stack([val_fit_sphere(c) for c in cpts])))
        t_c = per_item_time(lambda i: val_fit_sphere(cpts[i % len(cpts)]), 200)
        rows[0]["clifford_per_s"] = 1.0 / t_c
        rows[0]["ratio_vs_clifford"] = t_c * rows[0]["cga_per_s"]
        rows[0]["clifford_max_rel_diff"] = float(
            max(
                np.max(np.abs(ours[1] / theirs[1] - 1)),
                np.max(np.linalg.norm(ours[0] - theirs[0], axis=-1) / np.abs(ours[1])),
            )
        )
    except Exception as err:  # report whatever clifford raises, as a result
        rows[0]["clifford"] = f"fails: {type(err).__name__}: {err}"[:200]
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 1e3, 1e4 and 1e4 fit cells")
    parser.add_argument("--out", type=Path, default=HERE / "results" / "cga.json")
    args = parser.parse_args()
    sizes = (1_000, 10_000) if args.quick else (1_000, 100_000, 1_000_000)
    cells = 10_000 if args.quick else 100_000
    rng = np.random.default_rng(0)
    kg, cl = make_kingdon(), make_clifford()
    rows = []
    for n in sizes:
        rows += bench_products(n, rng, kg, cl)
    rows += bench_fits(cells, rng)
    fresh = [bench_fresh_memory(n, rng) for n in sizes[1:]]
    heap = heap_for_large_arrays()
    heap_rows = []
    if heap:
        for n in sizes:
            heap_rows += bench_products(n, rng, kg, cl, with_clifford=False)
    for r in heap_rows:
        r["workload"] += " [heap]"
    report(rows + heap_rows)
    for f in fresh:
        print(
            f"N={f['n']:>8} "
            + "  ".join(f"{k[:-2]} {v * 1e3:.2f} ms" for k, v in f.items() if k != "n")
        )
    write_json(
        args.out,
        {
            "command": "python tools/bench/cga.py" + (" --quick" if args.quick else ""),
            "machine": {
                "cpu_count": os.cpu_count(),
                "platform": platform.platform(),
                "python": platform.python_version(),
                "load_average_1min": os.getloadavg()[0],
            },
            "versions": {p: version(p) for p in ("numpy", "kingdon", "clifford")},
            "threads": 1,
            "results": rows,
            "results_heap_allocations": heap_rows,
            "fresh_memory_breakdown": fresh,
        },
    )
    print(f"wrote {args.out}")


def report(rows: list[dict]) -> None:
    for r in rows:
        line = f"{r['workload']:<40} N={r['n']:>8}  cga {r['cga_per_s'] / 1e6:8.2f} M/s"
        if "kingdon_per_s" in r:
            line += f"  kingdon {r['kingdon_per_s'] / 1e6:7.2f} M/s  x{r['ratio_vs_kingdon']:.2f}"
        if "kingdon_same_layout_per_s" in r:
            line += f" (same layout x{r['ratio_vs_kingdon_same_layout']:.2f})"
        if "clifford_per_s" in r:
            line += (
                f"  clifford {r['clifford_per_s'] / 1e6:6.3f} M/s  x{r['ratio_vs_clifford']:.0f}"
            )
        if "clifford_max_rel_diff" in r:
            line += f"  (max rel. diff {r['clifford_max_rel_diff']:.1e})"
        if "clifford" in r:
            line += f"  clifford fit: {r['clifford']}"
        print(line)


if __name__ == "__main__":
    main()
