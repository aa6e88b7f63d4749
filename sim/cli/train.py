"""``roughnav train``: learn a cost model by LEARCH from worlds and demonstrations.

The output folder ``M/`` receives ``checkpoint.safetensors`` after every iteration (written
atomically, so a killed run loses at most one iteration) and, at the end, the cost model:
``model.safetensors`` and ``config.json`` (see :mod:`learch.learning.costmodel`). Re-running the
same command with ``--resume`` continues from the checkpoint and ends with the same model as an
uninterrupted run; ``--iterations`` may be raised on resume to train further.

While a run trains, ``M/`` is locked (:func:`sim.cli._outputs.hold_output`): a second ``train``
into it, with ``--resume`` or ``--force`` or not, is refused. A refused run leaves no folder it
made, and a model folder may hold none of the run's inputs.

``evaluate`` and ``plan`` live in :mod:`sim.cli.evaluate`. Further learning commands
belong here, each added by its own ``_register_<name>(subparsers)`` call in :func:`register`.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
from pathlib import Path

from learch.errors import InputError
from learch.learning.config import TrainConfig
from learch.names import ACTIVATIONS, FEATURE_SPACES, METHODS, REGRESSORS, RULES, SLOPE_SCALES
from sim.cli._checks import add_executor_option
from sim.cli._options import add_config_options, config_from_args
from sim.cli._outputs import check_run_folder, hold_output

log = logging.getLogger(__name__)

CHECKPOINT_FILE = "checkpoint.safetensors"

TRAIN_CHOICES = {
    "features": FEATURE_SPACES,
    "rule": RULES,
    "regressor": REGRESSORS,
    "mlp.activation": ACTIVATIONS,
    "loss": ("gaussian", "binary"),
    "step_schedule": ("inv_sqrt", "constant"),
    "slope_scale": SLOPE_SCALES,
    "method": METHODS,
}
"""The allowed values of TrainConfig's string fields, for the CLI's choices."""

TRAIN_HELP = """\
Learn a cost function from demonstrations by LEARCH (docs/formulation.md section 2): each iteration
plans every demonstration loss-augmented, fits a regressor to the functional gradient and adds
it to the cost, until --iterations, early stopping on held-out validation demonstrations, or a
zero gradient. With --feedback-every K, every K iterations the stretches where the plans leave
their demonstrations are driven in MuJoCo on the training worlds, and failed drives raise the
cost around where they failed (physics feedback, section 6). The folder --out gets a checkpoint
after every iteration and the final model (model.safetensors + config.json). --resume continues
an interrupted run exactly.

--method maxent learns by deep maximum-entropy IRL instead (section 8 of docs/formulation.md):
one MLP cost exp(R(features)) trained by Adam on the demonstrations' negative log-likelihood
(the --maxent-* settings; the feature space, the MLP's layers, the validation split, the seed
and the slope coding are shared; --rule is recorded but a MaxEnt model's rule is always
exponentiated). It writes no checkpoint (so no --resume) and takes no physics feedback; its
model folder loads in evaluate, plan and demo like a LEARCH model.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the learning commands (``train``)."""
    _register_train(subparsers)


def _register_train(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "train",
        help="learn a cost model from demonstrations (LEARCH)",
        description=TRAIN_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--world", action="append", required=True, type=Path, metavar="W.npz",
        help="a training world (repeat for several)",
    )  # fmt: skip
    p.add_argument(
        "--demos",
        required=True,
        type=Path,
        metavar="D.geojson",
        help="demonstrations (GeoJSON), or one track (.csv of x,y rows) with a single --world",
    )
    p.add_argument("--out", required=True, type=Path, metavar="M/", help="model folder to write")
    p.add_argument("--resume", action="store_true", help="continue from M/checkpoint.safetensors")
    p.add_argument("--force", action="store_true", help="start afresh in a non-empty M/")
    p.add_argument(
        "--cell-size", type=float, default=4.0, metavar="M", help="cell edge, m (default 4)"
    )
    add_executor_option(p, "physics feedback's drives (--feedback-every)")
    add_config_options(
        p,
        TrainConfig,
        title="settings (TrainConfig fields; the MLP's without a prefix)",
        choices=TRAIN_CHOICES,
        prefixes={"mlp": "", "mlp.lm": "lm"},
        required=("features", "rule"),
    )
    p.set_defaults(func=run_train)


def _config(args: argparse.Namespace) -> TrainConfig:
    from sim.executors import parse_executor

    config = config_from_args(args, TrainConfig)
    spec = parse_executor(args.executor)
    if spec.is_cluster and not config.feedback_every:
        raise InputError(
            f"--executor {spec} runs physics feedback's drives; give --feedback-every K too "
            "(the planner's queries run on this machine's threads)"
        )
    if config.method == "maxent" and args.resume:
        raise InputError("--resume continues a LEARCH checkpoint; --method maxent writes none")
    if config.method == "maxent" and config.feedback_every:
        raise InputError("--feedback-every trains LEARCH models; --method maxent takes none")
    return config


def _check_out(args: argparse.Namespace) -> Path:
    return check_run_folder(
        args.out,
        [*args.world, args.demos],
        args.resume or args.force,
        what="model folder",
        hint="pass --resume to continue its training or --force to start afresh",
        staged=False,
    )


def run_train(args: argparse.Namespace) -> int:
    """Run ``roughnav train``."""
    config = _config(args)
    out = _check_out(args)
    with hold_output(out, "model folder"):
        _check_out(args)  # what changed before the lock was taken
        made = not out.exists()
        try:
            model = _train(args, config, out)
        except BaseException:
            if made and out.is_dir() and not any(out.iterdir()):
                out.rmdir()
            raise
    _report(out, model)
    return 0


def _train(args: argparse.Namespace, config: TrainConfig, out: Path):
    import sys

    from tqdm import tqdm

    from learch.learning.train import FeatureMap, train
    from learch.world.world import load_world
    from sim.cli._checks import read_tracks

    worlds = [load_world(path) for path in args.world]
    demos = read_tracks(args.demos, worlds, cell_size=args.cell_size)
    maps = [
        FeatureMap.from_world(w, config.features, args.cell_size, slope_scale=config.slope_scale)
        for w in worlds
    ]
    out.mkdir(exist_ok=True)
    ckpt = out / CHECKPOINT_FILE
    if args.force and not args.resume and ckpt.exists():
        ckpt.unlink()
    log.info("training on %d demonstrations over %d worlds", len(demos), len(worlds))
    maxent = config.method == "maxent"
    total = config.maxent.steps if maxent else config.iterations
    with tqdm(total=total, desc="train", file=sys.stderr, leave=False) as bar:

        def progress(entry, total: int) -> None:
            bar.n = entry.iteration
            val = entry.val_nll if maxent else entry.val_precision_within_one
            bar.set_postfix(
                objective=f"{entry.objective:.4g}",
                val=f"{val:.3f}" if val is not None else "-",
            )

        try:
            spec = args.executor
            with _feedback_drive(config, worlds, args.cell_size, spec) as drive:
                model = train(
                    maps,
                    demos,
                    config,
                    checkpoint=ckpt,
                    resume=args.resume,
                    progress=progress,
                    drive=drive,
                )
        except InputError as exc:
            if str(exc).startswith("demonstration"):  # name the file the demonstration is in
                raise InputError(f"--demos {args.demos}: {exc}") from None
            raise
    model.save(out)
    return model


@contextlib.contextmanager
def _feedback_drive(config: TrainConfig, worlds, cell_size: float, executor: str = "local"):
    """The MuJoCo drive function of physics feedback (None when it is off), on the executor
    ``executor`` names (:mod:`sim.executors`: by default a process pool of ``config.workers``
    processes) that lives as long as the training."""
    if not config.feedback_every:
        yield None
        return
    from sim.executors import open_executor, parse_executor
    from sim.feedback import physics_drive

    spec = parse_executor(executor)
    retried: list[str] = []
    with open_executor(spec, None if spec.is_cluster else config.workers) as pool:
        yield physics_drive(worlds, cell_size, pool, on_retry=lambda _, r: retried.append(r))
    if retried:
        log.warning("%d physics-feedback drive(s) ran again after their worker died", len(retried))


def _report(out: Path, model) -> None:
    info = model.training
    if info.get("method") == "maxent":
        nll = info.get("best_val_nll")
        nll_text = f", validation NLL {nll:.4g} nats per demonstration" if nll is not None else ""
        print(
            f"{out}: MaxEnt cost after {info['iterations_run']} steps ({info['stop_reason']}), "
            f"kept step {info['best_iteration']}{nll_text}"
        )
        return
    best = info["best_iteration"]
    hist = info["history"]
    val = hist[best - 1]["val_precision_within_one"] if best and hist else None
    val_text = f", validation precision within one cell {val:.3f}" if val is not None else ""
    print(
        f"{out}: {model.n_terms} terms after {info['iterations_run']} iterations "
        f"({info['stop_reason']}){val_text}"
    )
