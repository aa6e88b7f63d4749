"""Benchmark of LEARCH training (:func:`learch.learning.train.train`) and of its
Levenberg–Marquardt fit.

Workloads:

- **paper scale**: 100 noise-free expert demonstrations over two generated 200 m "mixed"
  worlds with 4 m cells (50 × 50 grids), hybrid features, the MLP (one hidden layer of 5)
  trained by LM, for both rules; early stopping is switched off (``patience`` = iterations),
  so all 50 iterations run. Target: under 60 s on 2 cores.
- **512²**: 100 demonstrations on one 512 m world with 1 m cells (a 512 × 512 grid), a few
  iterations; seconds per iteration. Target: under 5 s.
- **physics feedback**: the full demo's training (``ExperimentConfig(seed=0)``: its two
  training worlds and 100 demonstrations, hybrid and geometric, the demo's LEARCH settings
  with early stopping), without and with physics feedback (``feedback_every`` 5,
  ``feedback_drives`` 12, MuJoCo drives on a pool of 2 processes), side by side; the ratio
  of their wall times. Target: at most 2 (feedback at most doubles training).
- **MaxEnt beside LEARCH**: the full demo's training data (as above), hybrid features; the
  demo's LEARCH model (:func:`learch.experiment.run.train_model`) and its deep MaxEnt IRL
  model (:func:`learch.experiment.run.train_maxent_model`, default settings, early stopping on
  the validation NLL), each trained twice in the order LEARCH, MaxEnt, MaxEnt, LEARCH (so a
  drifting load weighs on both) and timed (wall and process CPU), then both scored on the
  demo's held-out demonstrations (median precision and NLL). Target: MaxEnt's training at
  most 2x LEARCH's.
- **LM against scipy**: one weighted fit of the size LEARCH makes at the paper's scale
  (3000 cells, 3 features, 5 hidden units, sign targets) by :func:`learch.learning.lm.fit_module`
  (with the training default of 50 iterations, and with 500) and by
  ``scipy.optimize.least_squares(method="lm")`` (MINPACK, finite-difference Jacobian, default
  tolerances) from the same start; wall times and final losses side by side.

Peak memory is the process's maximum resident set size (``ru_maxrss``) at the end; the
machine's load average at the end is recorded too, since other work on the machine slows
every timing. Data generation (worlds, features, demonstrations) is not timed. Run:
``python tools/bench/train.py [--quick] [--workloads ...] [--out PATH]``; it prints a summary
and writes JSON (default ``tools/bench/results/train.json``).
"""

from __future__ import annotations

import sys
from pathlib import Path

# tools/bench holds cga.py: drop this folder from the path so it cannot shadow the package.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import os
import platform
import resource
import time
from importlib.metadata import version

from learch.numerics import pin_at_startup

pin_at_startup()  # the CLI's numeric kernels, set before numpy loads (learch.numerics)

import numpy as np
import torch
from scipy.optimize import least_squares

from learch.demonstrations.expert import generate_demos
from learch.fileio import write_json
from learch.learning.lm import LMConfig, fit_module, flat_parameters
from learch.learning.regressors import MLPConfig, MLPRegressor
from learch.learning.train import FeatureMap, TrainConfig, train
from learch.world.generate import generate_world

HERE = Path(__file__).resolve().parent
WORKLOADS = ("lm_vs_scipy", "paper_scale", "grid_512", "physics_feedback", "maxent")


def _data(size_m: float, cell: float, n_demos: int, seeds: tuple[int, ...], min_sep: float):
    maps, demos = [], []
    for k, seed in enumerate(seeds):
        world = generate_world(seed, size_m=size_m, kind="mixed")
        maps.append(FeatureMap.from_world(world, "hybrid", cell))
        n = n_demos // len(seeds) + (k < n_demos % len(seeds))
        demos += generate_demos(world, n, seed, cell, min_separation_m=min_sep)
    return maps, demos


def paper_scale(iterations: int) -> dict:
    maps, demos = _data(200.0, 4.0, 100, (1, 2), 100.0)
    out = {"grid": list(maps[0].shape), "demos": len(demos), "iterations": iterations}
    for rule in ("exponentiated", "paper"):
        cfg = TrainConfig(rule=rule, iterations=iterations, patience=iterations)
        t0 = time.perf_counter()
        model = train(maps, demos, cfg)
        wall = time.perf_counter() - t0
        hist = model.history
        out[rule] = {
            "seconds": wall,
            "iterations_run": len(hist),
            "seconds_per_iteration_median": float(np.median([h["seconds"] for h in hist])),
            "objective_first_last": [hist[0]["objective"], hist[-1]["objective"]],
            "relative_objective_first_last": [
                hist[0]["relative_objective"],
                hist[-1]["relative_objective"],
            ],
            "best_val_precision_within_one": max(h["val_precision_within_one"] for h in hist),
            "samples_per_fit_median": float(np.median([h["n_samples"] for h in hist])),
        }
        print(f"paper scale, {rule}: {len(hist)} iterations in {wall:.1f} s "
              f"(target < 60 s); objective {hist[0]['objective']:.0f} -> "
              f"{hist[-1]['objective']:.0f}, relative {hist[0]['relative_objective']:.3f} -> "
              f"{hist[-1]['relative_objective']:.3f}")  # fmt: skip
    return out


def grid_512(iterations: int) -> dict:
    maps, demos = _data(512.0, 1.0, 100, (3,), 200.0)
    cfg = TrainConfig(iterations=iterations, patience=iterations)
    t0 = time.perf_counter()
    model = train(maps, demos, cfg)
    wall = time.perf_counter() - t0
    per = [h["seconds"] for h in model.history]
    print(f"512^2, 100 demos: {np.median(per):.2f} s per iteration (median of {len(per)}; "
          f"target < 5 s)")  # fmt: skip
    return {
        "grid": list(maps[0].shape),
        "demos": len(demos),
        "mean_demo_cells": float(np.mean([len(d.xy) for d in demos])),
        "seconds": wall,
        "seconds_per_iteration": per,
        "seconds_per_iteration_median": float(np.median(per)),
    }


def _warm_up(drive, world, cell_size: float) -> float:
    """Pay the one-off costs before anything is timed: the first ``torch.func`` fit of the
    process and the pool's workers' start (a short drive on each); returns the seconds spent."""
    from learch.learning.feedback import Stretch

    t0 = time.perf_counter()
    x = torch.zeros((50, 3), dtype=torch.float64)
    y = torch.ones(50, dtype=torch.float64)
    fit_module(MLPRegressor(3, seed=1).net, x, y, y / 50, LMConfig(max_iterations=2))
    r, c = (n // 2 for n in world.elevation.shape)
    r, c = int(r * world.resolution // cell_size), int(c * world.resolution // cell_size)
    drive([Stretch(world.world_id, 0, np.array([[r, c], [r, c + 1]]))] * 2)
    return time.perf_counter() - t0


def physics_feedback() -> dict:
    from learch.experiment import ExperimentConfig
    from learch.experiment.data import make_demos, make_worlds
    from learch.experiment.run import feature_maps, train_model
    from sim.feedback import physics_drive
    from sim.workers import worker_pool

    config = ExperimentConfig(seed=0)
    worlds = make_worlds(config, "train")
    demos = make_demos(config, "train", worlds)
    out: dict = {"demos": len(demos), "feedback_every": config.feedback_every,
                 "feedback_drives": config.feedback_drives,
                 "order": "off, on, on, off per feature space, after a warm-up"}  # fmt: skip
    with worker_pool(max_workers=2) as pool:
        drive = physics_drive(worlds, config.cell_size, pool)
        out["warm_up_seconds"] = _warm_up(drive, worlds[0], config.cell_size)
        for space in config.features:
            maps = feature_maps(config, worlds, space)
            runs: dict[str, list] = {"off": [], "on": []}
            # off, on, on, off: a load that drifts during the run weighs on both alike
            for label in ("off", "on", "on", "off"):
                t0 = time.perf_counter()
                fn = drive if label == "on" else None
                model = train_model(config, space, "exponentiated", maps, demos, drive=fn)
                hist = model.history
                runs[label].append({
                    "seconds": time.perf_counter() - t0,
                    "iterations_run": len(hist),
                    "terms": model.n_terms,
                    "drives": sum(h["drives"] for h in hist),
                    "drive_failures": sum(h["drive_failures"] for h in hist),
                    "drive_seconds": sum(h["drive_seconds"] for h in hist),
                })  # fmt: skip
            row = {label: {**r[0], "seconds": float(np.mean([x["seconds"] for x in r])),
                           "seconds_runs": [x["seconds"] for x in r],
                           "drive_seconds": float(np.mean([x["drive_seconds"] for x in r]))}
                   for label, r in runs.items()}  # fmt: skip
            row["ratio"] = row["on"]["seconds"] / row["off"]["seconds"]
            out[space] = row
            print(f"physics feedback, {space}: {row['off']['seconds']:.1f} s without, "
                  f"{row['on']['seconds']:.1f} s with ({row['on']['drives']} drives, "
                  f"{row['on']['drive_failures']} failed; mean of two runs each): ratio "
                  f"{row['ratio']:.2f} (target <= 2)")  # fmt: skip
    return out


def maxent() -> dict:
    from learch.experiment import ExperimentConfig
    from learch.experiment.data import make_demos, make_worlds
    from learch.experiment.run import (
        evaluate_all,
        feature_maps,
        train_maxent_model,
        train_model,
    )

    config = ExperimentConfig(seed=0, features=("hybrid",))
    worlds, tests = make_worlds(config, "train"), make_worlds(config, "test")
    demos, held_out = make_demos(config, "train", worlds), make_demos(config, "test", tests)
    maps = feature_maps(config, worlds, "hybrid")
    out: dict = {"grid": list(maps[0].shape), "demos": len(demos), "held_out": len(held_out)}
    fits = {
        "learch": lambda: train_model(config, "hybrid", "exponentiated", maps, demos),
        "maxent": lambda: train_maxent_model(config, "hybrid", maps, demos),
    }
    models, wall, cpu = {}, {"learch": [], "maxent": []}, {"learch": [], "maxent": []}
    # L, M, M, L: a load that drifts during the run weighs on both alike
    for name in ("learch", "maxent", "maxent", "learch"):
        t0, c0 = time.perf_counter(), time.process_time()
        models[name] = fits[name]()
        wall[name].append(time.perf_counter() - t0)
        cpu[name].append(time.process_time() - c0)
    for name, model in models.items():
        out[name] = {
            "seconds": float(np.mean(wall[name])),
            "seconds_runs": wall[name],
            "cpu_seconds": float(np.mean(cpu[name])),
            "iterations_run": model.training["iterations_run"],
            "stop_reason": model.training["stop_reason"],
            "best_iteration": model.training["best_iteration"],
        }
    out["ratio"] = out["maxent"]["seconds"] / out["learch"]["seconds"]
    out["cpu_ratio"] = out["maxent"]["cpu_seconds"] / out["learch"]["cpu_seconds"]
    evaluations = evaluate_all(config, models, tests, held_out)
    for name, ev in evaluations.items():
        summary = ev.metrics["summary"]
        out[name]["held_out"] = {
            m: summary[m]["median"] for m in ("precision", "precision_within_one", "nll")
        }
    for name in models:
        row, held = out[name], out[name]["held_out"]
        print(f"{name}: {row['iterations_run']} iterations in {row['seconds']:.1f} s "
              f"({row['stop_reason']}); held-out median precision {held['precision']:.3f}, "
              f"within one {held['precision_within_one']:.3f}, NLL {held['nll']:.1f}")  # fmt: skip
    print(f"MaxEnt / LEARCH training time: {out['ratio']:.2f} wall, {out['cpu_ratio']:.2f} CPU "
          "(target <= 2; two runs each, in the order L, M, M, L)")  # fmt: skip
    return out


def lm_vs_scipy() -> dict:
    rng = np.random.default_rng(0)
    x = rng.standard_normal((3000, 3))
    y = np.sign(np.tanh(x[:, 0] - 0.5 * x[:, 1] * x[:, 2]) + 0.3 * rng.standard_normal(3000))
    w = rng.uniform(0.1, 2.0, 3000)
    w /= w.sum()
    xt, yt, wt = (torch.from_numpy(a) for a in (x, y, w))
    theta0 = flat_parameters(MLPRegressor(3, seed=0).net).numpy().copy()
    out: dict = {"samples": 3000}
    torch.set_num_threads(1)
    t0 = time.perf_counter()  # the first torch.func call of a process pays a one-off set-up
    fit_module(MLPRegressor(3, seed=1).net, xt[:50], yt[:50], wt[:50], LMConfig(max_iterations=2))
    out["first_call_setup_seconds"] = time.perf_counter() - t0
    for name, cfg in (("ours_training_default", MLPConfig().lm),
                      ("ours_500_iterations", LMConfig(max_iterations=500))):  # fmt: skip
        net = MLPRegressor(3, seed=0).net
        t0 = time.perf_counter()
        res = fit_module(net, xt, yt, wt, cfg)
        out[name] = {"seconds": time.perf_counter() - t0, "loss": res.loss,
                     "iterations": res.iterations, "reason": res.reason}  # fmt: skip

    def residuals(theta: np.ndarray) -> np.ndarray:
        w1, b1 = theta[:15].reshape(5, 3), theta[15:20]
        w2, b2 = theta[20:25].reshape(1, 5), theta[25:]
        return np.sqrt(w) * ((np.tanh(x @ w1.T + b1) @ w2.T + b2)[:, 0] - y)

    t0 = time.perf_counter()
    ref = least_squares(residuals, theta0, method="lm")
    out["scipy_lm_default"] = {"seconds": time.perf_counter() - t0, "loss": float(ref.cost),
                               "nfev": int(ref.nfev)}  # fmt: skip
    print(f"first torch.func fit of the process: {out['first_call_setup_seconds']:.2f} s")
    for name, r in out.items():
        if isinstance(r, dict):
            print(f"LM fit 3000 x 3 -> 5 -> 1, {name}: {r['seconds']:.2f} s, loss {r['loss']:.6g}")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer iterations")
    parser.add_argument("--out", type=Path, default=HERE / "results" / "train.json")
    parser.add_argument(
        "--workloads", nargs="+", choices=WORKLOADS, default=list(WORKLOADS),
        help="which workloads to run (default: all)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    runs = {
        "lm_vs_scipy": lm_vs_scipy,
        "paper_scale": lambda: paper_scale(10 if args.quick else 50),
        "grid_512": lambda: grid_512(2 if args.quick else 6),
        "physics_feedback": physics_feedback,
        "maxent": maxent,
    }
    results = {
        "machine": {
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "torch": version("torch"),
            "numpy": version("numpy"),
            "scipy": version("scipy"),
        },
        **{name: runs[name]() for name in args.workloads},
    }
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    results["peak_rss_mb"] = peak_mb
    results["load_average_1_5_15_min_at_end"] = list(os.getloadavg())
    print(f"peak memory (max RSS): {peak_mb:.0f} MB (target < 2048 MB)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
