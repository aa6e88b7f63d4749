"""Physics: MuJoCo scenes from worlds, the wheeled robot, path execution, recordings and the CLI.

Importing :mod:`sim` sets ``MUJOCO_GL=egl`` (unless already set) so that offscreen rendering,
when asked for, works headless; nothing here requires rendering. It also pins the numeric
kernels of numpy, torch and their BLAS libraries (:mod:`learch.numerics`), unless the
environment already chooses them, so that the CLI gives the same numbers on every x86-64
machine.
"""

import importlib
import os

from learch.numerics import pin_at_startup

os.environ.setdefault("MUJOCO_GL", "egl")
pin_at_startup()  # before anything loads numpy or torch

_EXPORTS = {
    "build_scene": "sim.scene",
    "export_scene": "sim.scene",
    "VegetationDrag": "learch.terrain.vegetation",
    "PursuitConfig": "sim.control",
    "DriveConfig": "sim.configs",
    "PhysicsConfig": "sim.configs",
    "Rollout": "sim.rollout",
    "VERDICTS": "sim.outcomes",
    "drive": "sim.rollout",
    "drive_batch": "sim.batch",
    "LocalConfig": "sim.configs",
    "refine_path": "sim.local",
    "NavConfig": "sim.configs",
    "calibrate": "sim.calibrate",
    "CalibrationConfig": "sim.calibrate",
}
"""Public names, imported lazily (so that ``import sim.cli`` does not pay for MuJoCo)."""

__all__: list[str] = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'sim' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
