"""Scene benchmark: building MuJoCo scenes, with rock meshes from trimesh's convex hull (the
peer) and from :func:`sim.scene.convex_hull`, side by side in one process.

Usage::

    python tools/bench/scene.py [--seeds 0 1 2] [--size-m 200] [--rounds 3]
                                [--out tools/bench/results/scene.json]

For the ``mixed`` world of each seed (``--size-m`` on a side, 200 m as the demo's):

1. **Rock hulls.** The points of every rock (:func:`sim.scene.rock_points`) get their hull from
   ``trimesh.convex.convex_hull`` and from :func:`sim.scene.convex_hull`, the two taking turns
   round by round; the best round counts. Both must give the same vertices and faces.
2. **Whole scenes.** :func:`sim.scene.build_scene` (no visuals, as rollouts build it) with its
   per-process rock cache cleared before each build, once with the rocks' hulls from trimesh
   and once from :func:`sim.scene.convex_hull`, in turn; the best round counts. The two
   compiled models must be equal (mesh vertices, faces and hull graphs, geom and body poses,
   masses and inertias).

Times are wall seconds (``time.perf_counter``) of this one process.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import platform
import sys
import time
from pathlib import Path

# This folder holds a sim.py; run as a script, it would shadow the sim package.
if sys.path and Path(sys.path[0] or ".").resolve() == Path(__file__).resolve().parent:
    sys.path.pop(0)

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

import numpy as np
import trimesh

import sim.scene as scene
from learch.fileio import write_json
from learch.world.generate import generate_world

RESULTS = Path(__file__).parent / "results" / "scene.json"
MODEL_FIELDS = (
    "mesh_vert", "mesh_face", "mesh_graph", "geom_pos", "geom_size", "body_pos", "body_mass",
    "body_inertia", "hfield_data",
)  # fmt: skip


def trimesh_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The peer: trimesh's own convex hull, as arrays."""
    mesh = trimesh.convex.convex_hull(points)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _digest(model) -> str:
    h = hashlib.sha256()
    for name in MODEL_FIELDS:
        h.update(np.ascontiguousarray(getattr(model, name)).tobytes())
    return h.hexdigest()


def _build(world, hull) -> tuple[float, str]:
    own = scene.convex_hull
    scene.convex_hull = hull
    scene._rock_arrays.cache_clear()
    try:
        t0 = time.perf_counter()
        model = scene.build_scene(world, visuals=False)
        return time.perf_counter() - t0, _digest(model)
    finally:
        scene.convex_hull = own
        scene._rock_arrays.cache_clear()


def bench_world(seed: int, size_m: float, rounds: int) -> dict:
    world = generate_world(seed, size_m=size_m, kind="mixed")
    clouds = [
        scene.rock_points(float(r), float(h), int(s))
        for r, h, s in zip(world.rock_radius, world.rock_height, world.rock_seed, strict=True)
    ]
    for pts in clouds:
        ours, peer = scene.convex_hull(pts), trimesh_hull(pts)
        if not all(np.array_equal(a, b) for a, b in zip(ours, peer, strict=True)):
            raise SystemExit(f"seed {seed}: a rock's hull differs from trimesh's")
    hull_s = {"trimesh": np.inf, "roughnav": np.inf}
    build_s = dict(hull_s)
    digests = {}
    for _ in range(rounds):
        for name, hull in (("trimesh", trimesh_hull), ("roughnav", scene.convex_hull)):
            t0 = time.perf_counter()
            for pts in clouds:
                hull(pts)
            hull_s[name] = min(hull_s[name], time.perf_counter() - t0)
            seconds, digests[name] = _build(world, hull)
            build_s[name] = min(build_s[name], seconds)
    if digests["trimesh"] != digests["roughnav"]:
        raise SystemExit(f"seed {seed}: the compiled scenes differ")
    row = {
        "world": world.world_id,
        "rocks": len(clouds),
        "hull_ms_per_rock": {k: 1e3 * v / max(len(clouds), 1) for k, v in hull_s.items()},
        "hull_speedup": hull_s["trimesh"] / hull_s["roughnav"],
        "build_scene_s": build_s,
        "build_speedup": build_s["trimesh"] / build_s["roughnav"],
        "models_equal": True,
    }
    print(
        f"{world.world_id}: {len(clouds)} rocks; hulls {hull_s['trimesh']:.3f} s (trimesh) vs "
        f"{hull_s['roughnav']:.3f} s, {row['hull_speedup']:.1f}x; build_scene "
        f"{build_s['trimesh']:.3f} s vs {build_s['roughnav']:.3f} s, {row['build_speedup']:.2f}x; "
        "the same compiled model",
        flush=True,
    )
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--size-m", type=float, default=200.0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.rounds < 1 or not args.size_m >= 16.0:
        parser.error("--rounds must be >= 1 and --size-m >= 16")
    rows = [bench_world(seed, args.size_m, args.rounds) for seed in args.seeds]
    result = {
        "command": "python tools/bench/scene.py "
        + " ".join(sys.argv[1:] if argv is None else argv),
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "versions": {"trimesh": trimesh.__version__, "python": platform.python_version()},
        "worlds": rows,
        "load_average_1_5_15_min_at_end": list(os.getloadavg()),
    }
    write_json(args.out, result)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
