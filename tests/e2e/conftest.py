"""Fixtures of the hostile-input suite (``test_hostile_*.py``), built once per session, small."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hostile_helpers import CLI, assert_succeeded, assert_unchanged, snapshot


@pytest.fixture(scope="session")
def cli():
    """Runs ``roughnav ARGS`` in a folder (see :class:`hostile_helpers.CLI`)."""
    runner = CLI()
    yield runner
    runner.close()


@dataclass
class Inputs:
    """A small world, demonstrations on it and a model trained on them, in ``folder``."""

    folder: Path
    world_id: str
    bounds: tuple[float, float, float, float]
    start: str
    """``X,Y`` of a passable cell centre (a demonstration's first point)."""
    goal: str
    """``X,Y`` of another passable cell centre (that demonstration's last point)."""


@pytest.fixture(scope="session")
def hostile_inputs(tmp_path_factory, cli) -> Inputs:
    from learch.demonstrations.expert import generate_demos
    from learch.demonstrations.tracks import save_geojson
    from learch.world.generate import generate_world
    from learch.world.world import save_world

    folder = tmp_path_factory.mktemp("hostile-inputs")
    world = generate_world(3, size_m=48.0, kind="mixed")
    save_world(world, folder / "w.npz")
    # The hand-set truth: its demonstrations leave LEARCH something to learn on a world this
    # small (under the calibrated one they are near-shortest paths, and no term is kept).
    demos = generate_demos(world, 6, seed=0, cell_size=4.0, min_separation_m=20.0, truth="handset")
    save_geojson(demos, folder / "d.geojson")
    save_geojson(demos[:1], folder / "one.geojson")
    (folder / "track.csv").write_text(
        "x,y\n" + "".join(f"{x!r},{y!r}\n" for x, y in demos[0].xy.tolist())
    )
    done = cli(
        "train", "--world", "w.npz", "--demos", "d.geojson", "--features", "hybrid",
        "--rule", "exponentiated", "--regressor", "mlp-lm", "--iterations", "3",
        "--out", "M", cwd=folder,
    )  # fmt: skip
    assert_succeeded(done)
    config = json.loads((folder / "M" / "config.json").read_text())
    assert config["etas"], "the fixture model must have at least one term"
    (x0, y0), (x1, y1) = demos[0].xy[0].tolist(), demos[0].xy[-1].tolist()
    return Inputs(folder, world.world_id, world.bounds, f"{x0!r},{y0!r}", f"{x1!r},{y1!r}")


@dataclass
class Case:
    """One case's folder, holding its own copies of the inputs; ``snap`` then ``unchanged``."""

    root: Path
    inputs: Inputs
    before: dict[str, str] = field(default_factory=dict)

    def snap(self) -> None:
        """Record every byte under the folder."""
        self.before = snapshot(self.root)

    def unchanged(self) -> None:
        """Assert that nothing under the folder changed since :meth:`snap`."""
        assert_unchanged(self.before, self.root)


@pytest.fixture
def case(tmp_path, hostile_inputs) -> Case:
    """``tmp_path`` holding copies of the inputs: ``w.npz``, ``d.geojson`` (six demonstrations),
    ``one.geojson`` and ``track.csv`` (the first one), and the model ``M/``."""
    for name in ("w.npz", "d.geojson", "one.geojson", "track.csv"):
        shutil.copy2(hostile_inputs.folder / name, tmp_path / name)
    shutil.copytree(hostile_inputs.folder / "M", tmp_path / "M")
    return Case(tmp_path, hostile_inputs)
