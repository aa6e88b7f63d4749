"""Physics: MuJoCo scenes from worlds, the wheeled robot, path execution, recordings and the CLI.

Importing :mod:`sim` sets ``MUJOCO_GL=egl`` (unless already set) so that offscreen rendering,
when asked for, works headless; nothing here requires rendering.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

__all__: list[str] = []
