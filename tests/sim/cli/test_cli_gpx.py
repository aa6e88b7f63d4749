"""``roughnav demos import`` and ``demos export`` as subprocesses: GPX in and out, refusals."""

import datetime as dt
import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("gpxpy")
pytest.importorskip("pyproj")
import gpxpy.gpx
import pyproj

from learch.demonstrations.tracks import Demo, load_geojson, save_geojson
from learch.world.world import World, save_world

ORIGIN = (499_900.0, 3_650_000.0)  # UTM zone 14N, Texas
T0 = dt.datetime(2024, 5, 1, 10, 0, 0, tzinfo=dt.UTC)


def _gpx(path, points, crs="EPSG:32614", waypoints=0):
    """A one-track GPX of ``(x, y, seconds after T0)`` points given in ``crs`` metres."""
    to_wgs84 = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
    gpx = gpxpy.gpx.GPX()
    if points:
        track = gpxpy.gpx.GPXTrack(name="walk")
        segment = gpxpy.gpx.GPXTrackSegment()
        for x, y, s in points:
            lon, lat = to_wgs84.transform(x, y)
            time = T0 + dt.timedelta(seconds=s)
            segment.points.append(gpxpy.gpx.GPXTrackPoint(lat, lon, time=time))
        track.segments.append(segment)
        gpx.tracks.append(track)
    for _ in range(waypoints):
        gpx.waypoints.append(gpxpy.gpx.GPXWaypoint(33.0, -99.0))
    path.write_text(gpx.to_xml())
    return path


def _walk(dx, dy, n, t0=0.0):
    return [(ORIGIN[0] + dx + 2.0 * i, ORIGIN[1] + dy + 1.0 * i, t0 + i) for i in range(n)]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gpx")
    ground = np.zeros((400, 400))
    save_world(World(ground, origin=ORIGIN, world_id="tx", crs="EPSG:32614"), folder / "w.npz")
    save_world(World(ground, origin=ORIGIN, world_id="plain"), folder / "plain.npz")
    # 8 points, a 40 s pause, 6 points, then one point 60 s later: 2 pieces kept, 1 dropped
    walk = [*_walk(10, 10, 8), *_walk(30, 20, 6, t0=47.0), (ORIGIN[0] + 41, ORIGIN[1] + 25, 113)]
    _gpx(folder / "walk.gpx", walk)
    _gpx(folder / "outside.gpx", [*_walk(10, 10, 3), (ORIGIN[0] + 16, ORIGIN[1] + 230, 3.0)])
    _gpx(folder / "south.gpx", _walk(10, 10, 3), crs="EPSG:32714")
    _gpx(folder / "waypoints.gpx", [], waypoints=2)
    _gpx(folder / "lonely.gpx", [_walk(10, 10, 1)[0]])
    (folder / "broken.gpx").write_text("<gpx><trk><trkseg><trkpt lat='33'")
    (folder / "track.kml").write_text("<kml><Document/></kml>")
    xy = np.array([[ORIGIN[0] + 10, ORIGIN[1] + 10], [ORIGIN[0] + 12, ORIGIN[1] + 11]])
    save_geojson([Demo("elsewhere", xy)], folder / "elsewhere.geojson")
    save_geojson([Demo("plain", xy)], folder / "plain.geojson")
    return folder


def _run(folder, *args):
    cmd = [sys.executable, "-m", "sim.cli", "demos", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180, cwd=folder)


def test_import_export_import_round_trip(files, tmp_path):
    demos_path = tmp_path / "walk.geojson"
    done = _run(files, "import", "walk.gpx", "--world", "w.npz", "--out", demos_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [
        "read 15 track points in 1 track(s), 1 segment(s), from 1 file(s)",
        "split at 2 time gap(s) over 30 s and 0 distance gap(s) over 16.97 m",
        "kept 2 demonstration(s) of 14 points; dropped 1 piece(s) of 1 points",
        "dropped walk.gpx: track 0 'walk', segment 0, point 14: 1 point(s), a single point",
        f"wrote 2 demonstrations on world 'tx' to {demos_path}",
    ]
    written = json.loads(demos_path.read_text())
    assert written["crs"]["properties"]["name"] == "urn:ogc:def:crs:EPSG::32614"  # the world's
    feature = written["features"][1]
    assert feature["properties"]["times"][:2] == ["2024-05-01T10:00:47Z", "2024-05-01T10:00:48Z"]
    first = load_geojson(demos_path)
    gpx_path = tmp_path / "walk-out.gpx"
    done = _run(
        files, "export", demos_path, "--world", "w.npz", "--format", "gpx", "--out", gpx_path
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"wrote 2 tracks (2 with times, 14 points) on world 'tx' to {gpx_path}\n"
    again_path = tmp_path / "again.geojson"
    done = _run(files, "import", gpx_path, "--world", "w.npz", "--out", again_path)
    assert done.returncode == 0, done.stderr
    again = load_geojson(again_path)
    assert len(again) == len(first) == 2
    for a, b in zip(first, again, strict=True):
        assert np.abs(a.xy - b.xy).max() < 1e-3  # metres
        np.testing.assert_array_equal(a.times, b.times)
    # one longer pause allowed: the first two pieces join
    joined = tmp_path / "joined.geojson"
    args = ["walk.gpx", "--world", "w.npz", "--max-gap-s", "45", "--out", joined]
    done = _run(files, "import", *args)
    assert done.returncode == 0, done.stderr
    assert [len(d.xy) for d in load_geojson(joined)] == [14]


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["import", "outside.gpx", "--world", "w.npz"], "point 3: lat "),
        (["import", "outside.gpx", "--world", "w.npz"], "m outside the map of world 'tx'"),
        (["import", "south.gpx", "--world", "w.npz"], "another UTM zone or hemisphere?"),
        (["import", "walk.gpx", "--world", "plain.npz"], "plain.npz: world 'plain' has no crs"),
        (["import", "waypoints.gpx", "--world", "w.npz"], "no track points to read (it holds 2 "),
        (["import", "lonely.gpx", "--world", "w.npz"], "no piece of the tracks has 2 or more"),
        (["import", "broken.gpx", "--world", "w.npz"], "broken.gpx: not a valid GPX file"),
        (["import", "track.kml", "--world", "w.npz"], "the root element is <kml>, not <gpx>"),
        (["import", "w.npz", "--world", "w.npz"], "w.npz: not a GPX file (not UTF-8 text"),
        (["import", "gone.gpx", "--world", "w.npz"], "gone.gpx: file does not exist"),
        # the options are checked first, before the world is read
        (["import", "walk.gpx", "--world", "plain.npz", "--max-gap-s", "0"], "max_gap_s must be"),
        (["import", "walk.gpx", "--world", "gone.npz", "--max-gap-m", "nan"], "max_gap_m must be"),
        (["import", "walk.gpx", "--world", "gone.npz", "--cell-size", "-4"], "cell_size must be"),
        (["export", "plain.geojson", "--world", "plain.npz"], "world 'plain' has no crs"),
        (["export", "elsewhere.geojson", "--world", "w.npz"], "world_id 'elsewhere' is not among"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_no_output(files, tmp_path, args, expected):
    out = tmp_path / ("out.gpx" if args[0] == "export" else "out.geojson")
    done = _run(files, *args, "--out", out)
    assert done.returncode == 2, done.stdout + done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("roughnav: error: "), done.stderr
    assert expected in lines[0]
    assert not out.exists() and done.stdout == ""


def test_an_existing_output_is_kept_without_force(files, tmp_path):
    out = tmp_path / "t.gpx"
    out.write_text("keep")
    done = _run(files, "export", "plain.geojson", "--world", "w.npz", "--out", out)
    assert done.returncode == 2 and "pass --force" in done.stderr
    assert out.read_text() == "keep"
    done = _run(files, "import", "walk.gpx", "--world", "w.npz", "--out", out)
    assert done.returncode == 2 and "pass --force" in done.stderr
    done = _run(files, "import", "walk.gpx", "--world", "w.npz", "--out", "walk.gpx", "--force")
    assert done.returncode == 2 and "is the input walk.gpx" in done.stderr
    done = _run(files, "import", "walk.gpx", "--world", "w.npz", "--out", out, "--force")
    assert done.returncode == 0, done.stderr
    assert len(load_geojson(out)) == 2
