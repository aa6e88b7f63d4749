"""The main job: the paper's experiment end to end, then every planned path driven in MuJoCo.

:func:`run_demo` runs these stages into a run folder:

1. ``worlds``: seeded training and held-out worlds (:func:`learch.world.generate.generate_world`);
2. ``demos``: expert demonstrations on them (:func:`learch.demonstrations.expert.generate_demos`);
3. ``train``: one LEARCH cost model per feature space (:func:`learch.learning.train.train`), saved
   under
   ``models/<space>/``;
4. ``evaluate``: each model re-plans the held-out start/goal pairs
   (:func:`learch.evaluation.evaluate.evaluate_model`); so do a naive baseline on uniform cost (the
   shortest path) and, as the oracle, the hidden true cost;
5. ``drive``: the expert's paths and every planner's paths on the first ``rollouts`` held-out
   pairs are driven by the robot (:func:`sim.batch.drive_batch`) and get verdicts;
6. ``report``: figures, ``metrics.json``, ``run.rrd`` (rerun), ``report.md``, and the first
   held-out world's MuJoCo scene in ``scene/`` (open it with
   ``python -m mujoco.viewer --mjcf=scene/scene.xml``).

Everything derives from :class:`DemoConfig`; the same configuration gives the same
``metrics.json``, byte for byte.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from learch.errors import InputError

log = logging.getLogger(__name__)

STAGES = ("worlds", "demos", "train", "evaluate", "drive", "report")
"""The stages of :func:`run_demo`, in order."""

BASELINE = "shortest"
"""Name of the naive baseline planner: uniform cost, i.e. the shortest 8-connected path."""

EXPERT = "expert"
"""Name under which the expert's own paths are driven, as the reference."""

ORACLE = "true-cost"
"""Name of the oracle planner in the learning metrics: the hidden true cost itself. With a
human-like expert it bounds what any learned cost can reach on the precision metrics."""


@dataclass(frozen=True)
class DemoConfig:
    """Settings of :func:`run_demo`. The defaults are the full demo."""

    seed: int = 0
    """Seed of every random choice: worlds, demonstrations, training, bootstrap."""
    size_m: float = 200.0
    """Edge of each square world, metres (the paper's 200 m)."""
    cell_size: float = 4.0
    """Edge of a planning cell, metres (the paper's 4 m)."""
    kind: str = "mixed"
    """World preset (see :data:`learch.world.generate.WORLD_KINDS`)."""
    train_worlds: int = 2
    """Number of training worlds."""
    test_worlds: int = 2
    """Number of held-out worlds."""
    train_demos: int = 100
    """Training demonstrations, shared evenly over the training worlds."""
    test_demos: int = 100
    """Held-out demonstrations, shared evenly over the held-out worlds."""
    human_noise: bool = False
    """Give the expert human-like imperfection (:class:`learch.demonstrations.expert.ExpertNoise`);
    off, the
    demonstrations are exact optima of the hidden true cost, as in tools/reproduce_paper.py."""
    features: tuple[str, ...] = ("hybrid", "geometric")
    """Feature spaces to train a cost model on."""
    rule: str = "exponentiated"
    """LEARCH update rule: ``"paper"`` or ``"exponentiated"``."""
    iterations: int = 30
    """Most LEARCH iterations per model (early stopping may end sooner)."""
    rollouts: int = 100
    """Held-out pairs whose paths are driven, per planner (at most ``test_demos``)."""
    record_rollouts: int = 10
    """Rollouts per planner put into the rerun recording (they are on the first world)."""
    workers: int | None = None
    """Processes for the rollouts and threads for the planner; None uses every core."""

    def __post_init__(self) -> None:
        for name in ("train_worlds", "test_worlds", "train_demos", "test_demos", "iterations"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        for name in ("rollouts", "record_rollouts"):
            if int(getattr(self, name)) < 0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        from learch.names import FEATURE_SPACES, WORLD_KINDS

        unknown = [f for f in self.features if f not in FEATURE_SPACES]
        if not self.features or unknown:
            raise InputError(
                f"features must name feature spaces among {FEATURE_SPACES}, got "
                f"{tuple(self.features)!r}"
            )
        if self.rule not in ("paper", "exponentiated"):
            raise InputError(f"rule must be 'paper' or 'exponentiated', got {self.rule!r}")
        if self.kind not in WORLD_KINDS:
            raise InputError(f"kind must be one of {WORLD_KINDS}, got {self.kind!r}")
        if not self.size_m > 0 or not self.cell_size > 0:
            raise InputError(
                f"size_m and cell_size must be > 0 m, got {self.size_m!r} and {self.cell_size!r}"
            )

    @classmethod
    def quick(cls, **changes: Any) -> DemoConfig:
        """The ``--quick`` configuration: fewer demonstrations, iterations and rollouts."""
        base = {
            "train_worlds": 1,
            "test_worlds": 1,
            "train_demos": 30,
            "test_demos": 20,
            "iterations": 12,
            "rollouts": 6,
            "record_rollouts": 6,
        }
        return cls(**{**base, **changes})

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe settings."""
        out = dataclasses.asdict(self)
        out["features"] = list(self.features)
        return out


ProgressFactory = Callable[[Sequence[Any], str], Sequence[Any]]
"""Wraps an iterable with a progress display: ``progress(items, description)``."""


def _plain(items: Sequence[Any], desc: str) -> Sequence[Any]:
    return items


def _spread(total: int, parts: int) -> list[int]:
    """``total`` split into ``parts`` near-equal counts, the first ones larger."""
    return [total // parts + (i < total % parts) for i in range(parts)]


def make_worlds(config: DemoConfig) -> tuple[list, list]:
    """The training and held-out worlds: seeds ``1000 seed + i`` and ``1000 seed + 500 + i``."""
    from learch.world.generate import generate_world

    def world(s: int):
        return generate_world(s, size_m=config.size_m, kind=config.kind)

    base = 1000 * config.seed
    train = [world(base + i) for i in range(config.train_worlds)]
    test = [world(base + 500 + i) for i in range(config.test_worlds)]
    return train, test


def make_demos(worlds: Sequence, n: int, seed: np.random.SeedSequence, config: DemoConfig) -> list:
    """``n`` expert demonstrations spread over ``worlds``, one child seed per world."""
    from learch.demonstrations.expert import ExpertNoise, generate_demos

    noise = ExpertNoise() if config.human_noise else None
    min_sep = min(100.0, 0.5 * config.size_m)
    demos: list = []
    for world, k, child in zip(
        worlds, _spread(n, len(worlds)), seed.spawn(len(worlds)), strict=True
    ):
        demos += generate_demos(
            world,
            k,
            np.random.default_rng(child),
            config.cell_size,
            noise=noise,
            min_separation_m=min_sep,
        )
    return demos


def train_model(space: str, worlds: Sequence, demos: Sequence, config: DemoConfig, folder: Path):
    """Train and save one cost model on ``space``; returns the :class:`CostModel`."""
    from learch.learning.train import FeatureMap, TrainConfig, train

    maps = [FeatureMap.from_world(w, space, config.cell_size) for w in worlds]
    settings = TrainConfig(
        features=space,
        rule=config.rule,
        iterations=config.iterations,
        seed=config.seed,
        workers=config.workers,
    )
    folder.mkdir(parents=True, exist_ok=True)
    model = train(maps, demos, settings, checkpoint=folder / "checkpoint.safetensors")
    model.save(folder)
    return model


def plan_pairs(worlds: Sequence, demos: Sequence, config: DemoConfig, cost_of) -> list:
    """Each demonstration's start and goal joined on ``cost_of(world)``, an ``(R, C)`` grid."""
    from learch.demonstrations.tracks import demo_cells
    from learch.planning.planner import plan_many

    planned: list = [None] * len(demos)
    for world in worlds:
        idx = [i for i, d in enumerate(demos) if d.world_id == world.world_id]
        if not idx:
            continue
        cells = [demo_cells(demos[i], world, config.cell_size) for i in idx]
        starts = np.array([c[0] for c in cells])
        goals = np.array([c[-1] for c in cells])
        results = plan_many(
            cost_of(world),
            starts,
            goals,
            config.cell_size,
            workers=config.workers,
            on_no_path="none",
        )
        for i, result in zip(idx, results, strict=True):
            planned[i] = None if result is None else result[0]
    return planned


def drive_all(
    worlds: Sequence,
    paths: dict[str, list],
    demos: Sequence,
    executor: Executor,
    progress: ProgressFactory,
    chunk: int = 16,
) -> dict[str, list]:
    """Drive every polyline of ``paths`` (planner name to one entry per demo, or None).

    The rollouts go to :func:`sim.batch.drive_batch` in chunks of ``chunk`` on one world, so
    that ``progress`` can follow them.

    Returns, per planner, one rollout per demonstration index that had a path, as
    ``(demo_index, Rollout)`` pairs, in index order.
    """
    from sim.batch import drive_batch

    by_id = {w.world_id: w for w in worlds}
    jobs = [
        (demos[i].world_id, name, i, xy)
        for name, per_demo in paths.items()
        for i, xy in enumerate(per_demo)
        if xy is not None
    ]
    groups = [[job for job in jobs if job[0] == wid] for wid in dict.fromkeys(j[0] for j in jobs)]
    chunks = [group[k : k + chunk] for group in groups for k in range(0, len(group), chunk)]
    out: dict[str, list] = {name: [] for name in paths}
    for batch in progress(chunks, f"drive ({len(jobs)} rollouts)"):
        rollouts = drive_batch(by_id[batch[0][0]], [xy for *_, xy in batch], executor=executor)
        for (_, name, i, _), rollout in zip(batch, rollouts, strict=True):
            out[name].append((i, rollout))
    for pairs in out.values():
        pairs.sort(key=lambda pair: pair[0])
    return out


def run_demo(
    config: DemoConfig,
    out: Path,
    progress: ProgressFactory | None = None,
    executor: Executor | None = None,
) -> dict[str, Any]:
    """Run the whole experiment into the (empty, existing) folder ``out``.

    Parameters
    ----------
    config : DemoConfig
    out : Path
        The run folder; the caller stages it (see :func:`sim.cli._checks.staged_run_folder`).
    progress : callable, optional
        ``progress(items, description)`` wraps each stage's loop, e.g. a progress bar.
    executor : concurrent.futures.Executor, optional
        Where the rollouts run; default a process pool over ``config.workers`` processes.

    Returns
    -------
    dict
        The content written to ``metrics.json``.
    """
    from learch.evaluation.evaluate import evaluate_model
    from learch.evaluation.metrics import evaluate_paths
    from learch.fileio import write_json
    from learch.planning.planner import cells_to_polyline
    from sim.report import summarize_rollouts, write_report
    from sim.scene import export_scene

    progress = progress or _plain
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(stage: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[stage] = round(now - clock, 1)
        clock = now

    train_worlds, test_worlds = make_worlds(config)
    lap("worlds")
    seeds = np.random.SeedSequence(config.seed).spawn(2)
    train_demos = make_demos(train_worlds, config.train_demos, seeds[0], config)
    test_demos = make_demos(test_worlds, config.test_demos, seeds[1], config)
    lap("demos")

    models = {}
    for space in progress(list(config.features), "train"):
        models[space] = train_model(
            space, train_worlds, train_demos, config, out / "models" / space
        )
    lap("train")

    evaluations = {}
    for space in progress(list(models), "evaluate"):
        evaluations[space] = evaluate_model(
            models[space], test_worlds, test_demos, seed=config.seed, workers=config.workers
        )
    first = next(iter(evaluations.values()))
    truth = first.true_costs
    baseline = plan_pairs(
        test_worlds, test_demos, config, lambda w: np.ones(truth[w.world_id].shape)
    )
    oracle = plan_pairs(test_worlds, test_demos, config, lambda w: truth[w.world_id])
    learning = {space: ev.metrics["summary"] for space, ev in evaluations.items()}
    for name, planned in ((BASELINE, baseline), (ORACLE, oracle)):
        kept = [i for i, p in enumerate(planned) if p is not None]
        learning[name] = evaluate_paths(
            [planned[i] for i in kept],
            [first.examples[i] for i in kept],
            config.cell_size,
            [truth[test_demos[i].world_id] for i in kept],
            seed=config.seed,
        )["summary"]
    lap("evaluate")

    worlds_by_id = {w.world_id: w for w in test_worlds}
    n_drive = min(config.rollouts, len(test_demos))

    def polylines(cells_list: Sequence) -> list:
        return [
            None
            if c is None or i >= n_drive
            else cells_to_polyline(c, config.cell_size, worlds_by_id[test_demos[i].world_id].origin)
            for i, c in enumerate(cells_list)
        ]

    paths = {EXPERT: [d.xy if i < n_drive else None for i, d in enumerate(test_demos)]}
    paths.update({space: polylines(ev.planned) for space, ev in evaluations.items()})
    paths[BASELINE] = polylines(baseline)
    own_pool = executor is None
    pool = executor or ProcessPoolExecutor(max_workers=config.workers)
    try:
        driven = drive_all(test_worlds, paths, test_demos, pool, progress)
    finally:
        if own_pool:
            pool.shutdown()
    lap("drive")

    rollouts = {name: [r for _, r in pairs] for name, pairs in driven.items()}
    metrics: dict[str, Any] = {
        "config": config.to_dict(),
        "worlds": {
            "train": [w.world_id for w in train_worlds],
            "test": [w.world_id for w in test_worlds],
        },
        "learning": learning,
        "no_path": {space: ev.no_path for space, ev in evaluations.items()},
        "traversal": summarize_rollouts(rollouts, seed=config.seed),
        "rollouts": {
            name: [{"demo": i, **r.to_json()} for i, r in pairs] for name, pairs in driven.items()
        },
        "training": {
            space: {
                "iterations": len(m.history),
                "stop_reason": m.training.get("stop_reason"),
                "history": [
                    {k: v for k, v in record.items() if k != "seconds"} for record in m.history
                ],
            }
            for space, m in models.items()
        },
    }
    metrics["figures"] = write_figures(
        out, test_worlds[0], models, evaluations, test_demos, driven, config
    )
    metrics["recording"] = write_recording(
        out, test_worlds[0], evaluations, paths, driven, test_demos, config
    )
    (out / "scene").mkdir()
    metrics["scene"] = str(export_scene(test_worlds[0], out / "scene").relative_to(out))
    write_json(out / "metrics.json", metrics)
    write_report(out, metrics)
    lap("report")
    log.info("stage timings (s): %s", timings)
    return metrics


def _on_world(world, demos: Sequence, pairs: Sequence, limit: int | None = None) -> list:
    """The ``(demo_index, item)`` pairs whose demonstration lies on ``world``, at most ``limit``."""
    kept = [(i, x) for i, x in pairs if demos[i].world_id == world.world_id]
    return kept if limit is None else kept[:limit]


def write_figures(
    out: Path, world, models: dict, evaluations: dict, demos: Sequence, driven: dict, config
) -> list[str]:
    """Fig. 1-3, the training curves and the verdict map; returns the file names written."""
    from learch.evaluation.evaluate import write_evaluation_figures
    from learch.evaluation.figures import grid_extent, labelled_path_map
    from sim.outcomes import VERDICTS, verdict_hex

    names = list(models)
    written = write_evaluation_figures(
        out, names, list(models.values()), [world], demos, evaluations
    )
    shown = {
        name: _on_world(world, demos, pairs, config.record_rollouts)
        for name, pairs in driven.items()
    }
    traces = [
        r.trace["pos"][:, :2] for pairs in shown.values() for _, r in pairs if len(r.trace["pos"])
    ]
    verdicts = [r.verdict for pairs in shown.values() for _, r in pairs if len(r.trace["pos"])]
    if traces:
        truth = next(iter(evaluations.values())).true_costs[world.world_id]
        labelled_path_map(
            out / "verdict_map.png",
            truth,
            grid_extent(truth.shape, config.cell_size, world.origin),
            traces,
            verdicts,
            {v: verdict_hex(v) for v in VERDICTS},
            title=f"world {world.world_id}: driven paths by verdict (all planners)",
            background_label="true cost",
        )
        written.append("verdict_map.png")
    return written


def write_recording(
    out: Path, world, evaluations: dict, paths: dict, driven: dict, demos: Sequence, config
) -> str:
    """The rerun recording of the first held-out world; returns its file name."""
    from learch.world.aerial import render_aerial
    from sim.record.recording import record_run

    first = next(iter(evaluations.values()))
    cost_maps = {"true": first.true_costs[world.world_id]}
    cost_maps.update({space: ev.cost_maps[world.world_id] for space, ev in evaluations.items()})
    limit = config.record_rollouts
    on_world = {
        name: _on_world(world, demos, list(enumerate(per_demo)), None)
        for name, per_demo in paths.items()
    }
    lines = {
        ("demo" if name == EXPERT else f"planned/{name}"): [
            xy for _, xy in pairs if xy is not None
        ][:limit]
        for name, pairs in on_world.items()
    }
    rollouts = {
        name: [r for _, r in _on_world(world, demos, pairs, limit)]
        for name, pairs in driven.items()
    }
    record_run(
        out / "run.rrd",
        world,
        aerial=render_aerial(world),
        cost_maps=cost_maps,
        cell_size=config.cell_size,
        paths=lines,
        rollouts=rollouts,
    )
    return "run.rrd"
