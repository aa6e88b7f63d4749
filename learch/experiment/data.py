"""The worlds and demonstrations of an experiment, from its one seeding scheme.

See :mod:`learch.experiment` for the scheme; :func:`world_seeds` and :func:`demo_seeds` are
its two halves, so that a test (or a reader) can check it without generating anything.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from learch.errors import InputError
from learch.experiment.config import MAX_WORLDS, WORLD_RESOLUTION, ExperimentConfig, spread

SPLITS = ("train", "test")
"""The two splits of an experiment: training and held-out."""


def _split(split: str) -> int:
    if split not in SPLITS:
        raise InputError(f"split must be one of {SPLITS}, got {split!r}")
    return SPLITS.index(split)


def world_seeds(config: ExperimentConfig, split: str) -> list[int]:
    """Seeds of the worlds of ``split``: ``1000 seed + i`` (train), ``1000 seed + 500 + i`` (test).

    >>> world_seeds(ExperimentConfig(seed=2, test_worlds=3), "test")
    [2500, 2501, 2502]
    """
    index = _split(split)
    n = config.train_worlds if index == 0 else config.test_worlds
    base = 1000 * config.seed + MAX_WORLDS * index
    return [base + i for i in range(n)]


def demo_seeds(config: ExperimentConfig, split: str) -> list[np.random.SeedSequence]:
    """One seed per world of ``split``: ``SeedSequence(seed)``'s child 0 (train) or 1 (test),
    then that child's children, one per world in order.

    The same config and split give equal sequences on every call (each call starts afresh).
    """
    index = _split(split)
    n = config.train_worlds if index == 0 else config.test_worlds
    return np.random.SeedSequence(config.seed).spawn(len(SPLITS))[index].spawn(n)


def make_worlds(config: ExperimentConfig, split: str) -> list:
    """The worlds of ``split`` (``"train"`` or ``"test"``), from :func:`world_seeds`.

    Returns
    -------
    list of learch.world.world.World
        World ids ``f"{kind}-{seed}"``, distinct within and across the splits.
    """
    from learch.world.generate import generate_world

    return [
        generate_world(s, size_m=config.size_m, kind=config.kind, resolution=WORLD_RESOLUTION)
        for s in world_seeds(config, split)
    ]


def make_demos(config: ExperimentConfig, split: str, worlds: Sequence) -> list:
    """The expert's demonstrations of ``split`` on its ``worlds`` (from :func:`make_worlds`).

    ``train_demos`` (or ``test_demos``) are shared over the worlds by :func:`spread`, each
    world's drawn with its generator from :func:`demo_seeds`, exact optima of the true cost or,
    with ``human_noise``, human-like (:class:`learch.demonstrations.expert.ExpertNoise`).

    Returns
    -------
    list of learch.demonstrations.tracks.Demo
        World by world, in the order of ``worlds``.
    """
    from learch.demonstrations.expert import ExpertNoise, generate_demos

    index = _split(split)
    seeds = demo_seeds(config, split)
    if len(worlds) != len(seeds):
        raise InputError(f"worlds: {split} needs {len(seeds)} worlds, got {len(worlds)}")
    total = config.train_demos if index == 0 else config.test_demos
    noise = ExpertNoise() if config.human_noise else None
    demos: list = []
    for world, n, seed in zip(worlds, spread(total, len(worlds)), seeds, strict=True):
        demos += generate_demos(
            world,
            n,
            np.random.default_rng(seed),
            config.cell_size,
            noise=noise,
            min_separation_m=config.separation_m,
            truth=config.truth_model(),
        )
    return demos
