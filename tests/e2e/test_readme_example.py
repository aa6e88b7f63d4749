"""The README's worked example runs as written: real DEM, drawn map, GPX tracks, train, plan, drive.

The bash blocks that follow a ``<!-- worked-example -->`` marker in README.md are run, in order,
as one ``bash`` script (``set -euo pipefail``) in a fresh folder, with this interpreter's
``python`` and ``roughnav`` first on PATH and this tree first on PYTHONPATH. Then what each step
wrote is checked. About a minute on two cores.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
MARKER = "<!-- worked-example -->"
BLOCK = re.compile(re.escape(MARKER) + r"\s*\n```bash\n(.*?)\n```", re.DOTALL)


def example_blocks(text: str) -> list[str]:
    """The bash blocks right after each marker of ``text``, in order.

    Examples
    --------
    >>> example_blocks("a\\n<!-- worked-example -->\\n```bash\\necho 1\\n```\\n```bash\\nx\\n```")
    ['echo 1']
    """
    return BLOCK.findall(text)


def test_every_marker_is_followed_by_a_bash_block():
    text = (ROOT / "README.md").read_text()
    assert text.count(MARKER) == len(example_blocks(text)) >= 1


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    """The folder the README's example ran in, and what it printed."""
    folder = tmp_path_factory.mktemp("readme-example")
    script = "set -euo pipefail\n" + "\n".join(example_blocks((ROOT / "README.md").read_text()))
    binary = str(Path(sys.executable).parent)
    path = os.pathsep.join([binary, os.environ.get("PATH", "")])
    python_path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)
    env = {**os.environ, "PATH": path, "PYTHONPATH": python_path, "MUJOCO_GL": "egl"}
    done = subprocess.run(
        ["bash", "-c", script],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return folder, done.stdout


def test_the_dem_becomes_a_utm_world(example):
    from learch.world.world import load_world

    folder, _ = example
    world = load_world(folder / "site.npz")
    assert world.crs == "EPSG:32616"  # UTM 16 N: the DEM lies at 84.2 W, 36.6 N
    assert world.origin == (752000.0, 4066000.0) and world.shape == (600, 600)
    assert np.ptp(world.elevation) > 50.0  # a hillside, not a plain


def test_the_realised_world_annotates_to_the_drawn_map(example):
    from learch.terrain.annotate import annotate
    from learch.terrain.annotation_io import load_codes
    from learch.world.world import load_world

    folder, _ = example
    world = load_world(folder / "site-coded.npz")
    drawn = load_codes(world, 4.0, annotations=folder / "map.geojson")
    again = annotate(world, 4.0)
    np.testing.assert_array_equal(again.rubble, drawn.rubble)
    assert np.abs(again.vegetation - drawn.vegetation).max() <= 0.05
    # The rubble polygon: x 752140-752200, y 4066080-4066220, cells of 4 m from the origin.
    rubble = np.zeros(again.shape, dtype=bool)
    rubble[20:55, 35:50] = True
    np.testing.assert_array_equal(again.rubble == 1.0, rubble)
    assert np.all(np.abs(again.vegetation[45:70, 5:35] - 0.6) <= 0.05)
    assert world.crs == "EPSG:32616" and len(world.rock_xy) > 0 and len(world.plant_xy) > 0


def test_the_gpx_round_trip_keeps_the_demonstrations(example):
    from learch.demonstrations.tracks import load_geojson
    from learch.world.world import load_world

    folder, stdout = example
    world = load_world(folder / "site-coded.npz")
    expert = load_geojson(folder / "expert.geojson", world)
    tracks = load_geojson(folder / "tracks.geojson", world)
    assert len(expert) == len(tracks) == 30
    for a, b in zip(expert, tracks, strict=True):
        np.testing.assert_allclose(b.xy, a.xy, rtol=0, atol=1e-6)  # metres, through lat/lon
    assert (folder / "tracks.gpx").read_text().count("<trk>") == 30
    assert "kept 30 demonstration(s)" in stdout


def test_the_model_plans_a_path_the_robot_drives(example):
    import json

    folder, stdout = example
    assert (folder / "model" / "config.json").is_file()
    path = json.loads((folder / "path.geojson").read_text())
    xy = np.array(path["features"][0]["geometry"]["coordinates"])
    assert (
        np.linalg.norm(xy[0] - (752240, 4066030)) < 4
        and np.linalg.norm(xy[-1] - (752270, 4066170)) < 4
    )
    # The plan runs down the hillside east of the rocks: a five-iteration model is not relied
    # on to route around them (planned across them, the robot got stuck), so "reached" holds.
    run = json.loads((folder / "run" / "simulate.json").read_text())
    assert run["verdicts"] == {"reached": 1}
    assert re.search(r"path 0: reached after", stdout)
