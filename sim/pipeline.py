"""The main job: the paper's experiment end to end, then every planned path driven in MuJoCo.

:func:`run_demo` runs :func:`learch.experiment.run_experiment` (stages ``worlds``, ``demos``,
``train``, ``evaluate``: seeded worlds and expert demonstrations, one LEARCH cost model per
feature space saved under ``models/<name>/``, and every model and baseline scored on the
held-out demonstrations) and adds what needs physics and recording:

5. ``drive``: the expert's paths and the paths of every model and of the
   :attr:`DemoConfig.driven_baselines` on the first ``rollouts`` held-out pairs are driven by
   the robot (:func:`sim.batch.drive_batch`) and get verdicts; with
   :attr:`DemoConfig.navigate_pairs`, every model also navigates with sensing on the first
   pairs (:mod:`sim.navigate`), for ``metrics.json``'s ``"navigation"``;
6. ``report``: figures, ``run.rrd`` (rerun) and the first held-out world's MuJoCo scene in
   ``scene/`` (open it with ``python -m mujoco.viewer --mjcf=scene/scene.xml``); then
   ``metrics.json`` and ``report.md``, whose writing the clock no longer sees.

Everything derives from :class:`DemoConfig`; the same configuration gives the same
``metrics.json`` on any executor apart from its ``"timings"`` and ``"execution"`` (which
executor ran the rollouts, and how many rollouts and physics-feedback drives were run again
because their worker died: :func:`sim.batch.drive_batch`): per stage, wall and CPU seconds
(:class:`learch.experiment.StageClock`: this process's CPU, and apart the CPU of the rollout
processes, counted when the pool is shut down at the end of ``drive``).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from learch.errors import InputError
from learch.experiment import SHORTEST, TRUE_COST, ExperimentConfig, StageClock, run_experiment
from learch.experiment import STAGES as EXPERIMENT_STAGES
from learch.experiment.run import Progress, no_progress
from learch.numerics import numeric_environment

log = logging.getLogger(__name__)

STAGES = (*EXPERIMENT_STAGES, "drive", "report")
"""The stages of :func:`run_demo`, in order (the keys of ``metrics.json``'s ``timings``, with
``total``)."""

BASELINE = SHORTEST
"""Name of the naive baseline planner: uniform cost, i.e. the shortest 8-connected path."""

EXPERT = "expert"
"""Name under which the expert's own paths are driven, as the reference."""

ORACLE = TRUE_COST
"""Name of the oracle planner in the learning metrics: the hidden true cost itself. With a
human-like expert it bounds what any learned cost can reach on the precision metrics."""


@dataclass(frozen=True)
class DemoConfig(ExperimentConfig):
    """Settings of :func:`run_demo`: the experiment's, and the driving and recording. The
    defaults are the full demo."""

    rollouts: int = 100
    """Held-out pairs whose paths are driven, per planner (at most ``test_demos``)."""
    record_rollouts: int = 10
    """Rollouts per planner put into the rerun recording (they are on the first world)."""
    driven_baselines: tuple[str, ...] = (BASELINE,)
    """Baselines whose planned paths are driven too (each one of ``baselines``)."""
    navigate_pairs: int = 0
    """Held-out pairs (the first ones, at most ``rollouts``) between whose planned start and
    goal cells every model also navigates with sensing (:func:`sim.navigate.navigate`, default
    settings); 0 for none."""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("rollouts", "record_rollouts", "navigate_pairs"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 0:
                raise InputError(f"{name} must be an integer >= 0, got {value!r}")
        driven = (
            (self.driven_baselines,)
            if isinstance(self.driven_baselines, str)
            else tuple(self.driven_baselines)
        )
        if any(b not in self.baselines for b in driven) or len(set(driven)) < len(driven):
            raise InputError(
                f"driven_baselines must be distinct baselines among {self.baselines}, got "
                f"{driven!r}"
            )
        object.__setattr__(self, "driven_baselines", driven)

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


def drive_all(
    worlds: Sequence,
    paths: dict[str, list],
    demos: Sequence,
    executor: Executor,
    progress: Progress,
    chunk: int = 16,
    on_retry: Any = None,
) -> dict[str, list]:
    """Drive every polyline of ``paths`` (planner name to one entry per demo, or None).

    The rollouts go to :func:`sim.batch.drive_batch` in chunks of ``chunk`` on one world, so
    that ``progress`` can follow them; ``on_retry`` is :func:`sim.batch.drive_batch`'s.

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
        world, polylines = by_id[batch[0][0]], [xy for *_, xy in batch]
        rollouts = drive_batch(world, polylines, executor=executor, on_retry=on_retry)
        for (_, name, i, _), rollout in zip(batch, rollouts, strict=True):
            out[name].append((i, rollout))
    for pairs in out.values():
        pairs.sort(key=lambda pair: pair[0])
    return out


def survey_annotator(cell_size: float, slope_scale: str) -> Any:
    """The ``annotator`` of :func:`learch.experiment.run_experiment` for sensed features: an
    aerial LiDAR survey of the world in MuJoCo (:func:`sim.lidar.survey`, the default
    :class:`sim.configs.LidarConfig`) coded by :func:`learch.terrain.sensed.annotate_cloud`.
    Logs each world's returns and sparse cells."""
    from learch.terrain.sensed import annotate_cloud
    from sim.lidar import survey

    def annotate(world: Any) -> Any:
        cloud = survey(world)
        annotations, report = annotate_cloud(cloud, world, cell_size, slope_scale=slope_scale)
        log.info(
            "%s: sensed %d returns, %d sparse cells",
            world.world_id,
            len(cloud.xyz),
            int(report.sparse.sum()),
        )
        return annotations

    return annotate


def run_demo(
    config: DemoConfig,
    out: Path,
    progress: Progress | None = None,
    executor: Executor | None = None,
    executor_name: str | None = None,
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
        Where the rollouts (and the drives of physics feedback) run; default a process pool
        over ``config.workers`` processes, shut down at the end of ``drive`` (whose timing then
        includes its CPU; a pool passed in is not counted), for example one of
        :func:`sim.executors.open_executor`.
    executor_name : str, optional
        How ``metrics.json``'s ``execution`` names the executor (default: ``local`` for the
        default pool, else the executor's class name).

    Returns
    -------
    dict
        The content written to ``metrics.json``.
    """
    progress = progress or no_progress
    if executor is None:
        from sim.workers import worker_pool

        with worker_pool(max_workers=config.workers) as pool:
            return _run_demo(config, out, progress, pool, executor_name or "local", owned=True)
    name = executor_name or type(executor).__name__
    return _run_demo(config, out, progress, executor, name, owned=False)


def _run_demo(
    config: DemoConfig,
    out: Path,
    progress: Progress,
    executor: Executor,
    executor_name: str,
    owned: bool,
) -> dict:
    from learch.fileio import write_json
    from learch.planning.planner import cells_to_polyline
    from sim.failures import explain_failures, write_failure_maps
    from sim.feedback import physics_drive
    from sim.report import summarize_rollouts, write_report
    from sim.scene import export_scene

    clock = StageClock()
    retried: dict[str, list[str]] = {"rollouts": [], "feedback": []}  # reasons, one per retry

    def drive_factory(worlds: Sequence) -> Any:
        return physics_drive(
            worlds, config.cell_size, executor, on_retry=lambda _, r: retried["feedback"].append(r)
        )

    annotator = (
        survey_annotator(config.cell_size, config.slope_scale)
        if config.features_from == "sensed"
        else None
    )
    result = run_experiment(config, out / "models", progress, clock, drive_factory, annotator)
    test_worlds, test_demos = result.test_worlds, result.test_demos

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
    for name in (*result.models, *config.driven_baselines):
        paths[name] = polylines(result.evaluations[name].planned)
    driven = drive_all(
        test_worlds,
        paths,
        test_demos,
        executor,
        progress,
        on_retry=lambda _, reason: retried["rollouts"].append(reason),
    )
    navigations = navigate_all(
        test_worlds, result, min(config.navigate_pairs, n_drive), executor, progress, config.seed
    )
    if owned:  # the workers' CPU is counted once they are joined
        executor.shutdown(wait=True)
    clock.lap("drive")

    rollouts = {name: [r for _, r in pairs] for name, pairs in driven.items()}
    failures = explain_failures(test_worlds, test_demos, driven, failure_truth(config))
    metrics: dict[str, Any] = {
        "config": config.to_dict(),
        "worlds": {
            "train": [w.world_id for w in result.train_worlds],
            "test": [w.world_id for w in test_worlds],
        },
        "learning": result.learning(),
        "no_path": result.no_path(),
        "impassable_paths": result.impassable_paths(),
        "traversal": summarize_rollouts(rollouts, seed=config.seed),
        "rollouts": {
            name: [{"demo": i, **r.to_json()} for i, r in pairs] for name, pairs in driven.items()
        },
        "failures": failures,
        **({"navigation": navigation_metrics(navigations, driven)} if navigations else {}),
        "training": result.training(),
        "environment": numeric_environment(),
    }
    metrics["figures"] = write_figures(out, test_worlds[0], result, driven, config)
    metrics["figures"] += write_failure_maps(
        out,
        test_worlds,
        result.true_costs,
        test_demos,
        driven,
        failures.get(EXPERT, []),
        config.cell_size,
    )
    metrics["recording"] = write_recording(
        out, test_worlds[0], result, paths, driven, config, navigations
    )
    (out / "scene").mkdir()
    metrics["scene"] = str(export_scene(test_worlds[0], out / "scene").relative_to(out))
    clock.lap("report")
    metrics["timings"] = clock.to_dict()
    metrics["execution"] = {
        "executor": executor_name,
        "rollouts_retried": len(retried["rollouts"]),
        "feedback_drives_retried": len(retried["feedback"]),
    }
    write_json(out / "metrics.json", metrics)
    write_report(out, metrics)
    log.info("stage timings: %s", metrics["timings"])
    return metrics


def failure_truth(config: DemoConfig) -> Any:
    """The calibrated truth whose limits explain failures (the bundled one under ``handset``)."""
    from learch.terrain.truecost import CalibratedTruth

    truth = config.truth_model()
    return truth if isinstance(truth, CalibratedTruth) else CalibratedTruth()


def _on_world(world, demos: Sequence, pairs: Sequence, limit: int | None = None) -> list:
    """The ``(demo_index, item)`` pairs whose demonstration lies on ``world``, at most ``limit``."""
    kept = [(i, x) for i, x in pairs if demos[i].world_id == world.world_id]
    return kept if limit is None else kept[:limit]


def write_figures(out: Path, world, result, driven: dict, config: DemoConfig) -> list[str]:
    """Fig. 1-3 of the models, the training curves and the verdict map of the rollouts on
    ``world`` (an :class:`learch.experiment.ExperimentResult`); returns the file names."""
    from learch.evaluation.evaluate import write_evaluation_figures
    from learch.evaluation.figures import grid_extent, labelled_path_map
    from sim.outcomes import VERDICTS, verdict_hex

    models, demos = result.models, result.test_demos
    written = write_evaluation_figures(
        out, list(models), list(models.values()), [world], demos, result.evaluations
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
        truth = result.true_costs[world.world_id]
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
    out: Path,
    world,
    result,
    paths: dict,
    driven: dict,
    config: DemoConfig,
    navigations: dict | None = None,
) -> str:
    """The rerun recording of ``world``: its true and learned cost maps, the first
    ``record_rollouts`` demonstrated, planned and driven paths of each planner on it, and
    the navigations with sensing on it (the first one's known map and route over time);
    returns its file name."""
    from learch.world.aerial import aerial_image
    from sim.record.recording import record_run

    demos = result.test_demos
    cost_maps = {"true": result.true_costs[world.world_id]}
    cost_maps.update({n: result.evaluations[n].cost_maps[world.world_id] for n in result.models})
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
    history = None
    for name, pairs in (navigations or {}).items():
        kept = _on_world(world, demos, pairs, limit)
        if kept:
            rollouts[f"{name}-navigate"] = [nav.rollout for _, nav in kept]
            history = kept[0][1].history if history is None else history
    record_run(
        out / "run.rrd",
        world,
        aerial=aerial_image(world),
        cost_maps=cost_maps,
        cell_size=config.cell_size,
        paths=lines,
        rollouts=rollouts,
        navigation=history,
    )
    return "run.rrd"


def _navigate_job(world, model, start, goal, seed: int):
    from sim.navigate import navigate

    return navigate(world, model, start, goal, seed=seed)


def navigate_all(
    worlds: Sequence, result, pairs: int, executor: Executor, progress: Progress, seed: int
) -> dict[str, list]:
    """Every model navigates with sensing on the first ``pairs`` held-out pairs, from the
    centre of its planned path's first cell to that of its last (the full-map plan's ends).

    Returns, per model, ``(demo_index, NavResult)`` pairs in index order.
    """
    if pairs <= 0:
        return {}
    from learch.grid import cells_to_xy

    by_id = {w.world_id: w for w in worlds}
    demos = result.test_demos
    jobs = []
    for name, model in result.models.items():
        for i, cells in enumerate(result.evaluations[name].planned[:pairs]):
            if cells is None:
                continue
            world = by_id[demos[i].world_id]
            ends = cells_to_xy(np.asarray(cells)[[0, -1]], model.cell_size, world.origin)
            jobs.append((name, i, world, model, ends[0], ends[1]))
    futures = [executor.submit(_navigate_job, w, m, a, b, seed) for _, _, w, m, a, b in jobs]
    out: dict[str, list] = {name: [] for name in result.models}
    for (name, i, *_), future in zip(
        jobs, progress(futures, f"navigate ({len(jobs)} with sensing)"), strict=True
    ):
        out[name].append((i, future.result()))
    return out


def navigation_metrics(navigations: dict, driven: dict) -> dict:
    """Per model: success rate and times navigating with sensing, beside the full-map
    plan's rollouts on the same pairs; distance ratio on the pairs both reached."""
    from sim.report import summarize_rollouts

    out = {}
    for name, pairs in navigations.items():
        full = dict(driven.get(name, []))
        rows = [(i, nav, full.get(i)) for i, nav in pairs]
        nav_sum = summarize_rollouts({name: [nav.rollout for _, nav, _ in rows]})[name]
        full_runs = [f for _, _, f in rows if f is not None]
        full_sum = summarize_rollouts({name: full_runs})[name]
        both = [
            (nav.rollout, f)
            for _, nav, f in rows
            if f is not None and nav.rollout.verdict == f.verdict == "reached"
        ]
        out[name] = {
            "n": len(rows),
            "success_rate": nav_sum["success_rate"],
            "time_s": nav_sum["time_s"],
            "full_map_success_rate": full_sum["success_rate"],
            "full_map_time_s": full_sum["time_s"],
            "both_reached": len(both),
            "distance_ratio": (
                sum(a.distance_m for a, _ in both) / sum(b.distance_m for _, b in both)
                if both
                else None
            ),
            "replans_mean": float(np.mean([nav.replans for _, nav, _ in rows])) if rows else None,
            "seen_mean": float(np.mean([nav.seen for _, nav, _ in rows])) if rows else None,
            "pairs": [{"demo": i, **nav.to_json()} for i, nav, _ in rows],
        }
    return out
