"""GPX tracks in and out: projection, splitting, dropping, times, refusals, round trips."""

import datetime as dt
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("gpxpy")
pytest.importorskip("pyproj")
import gpxpy
import gpxpy.gpx
import pyproj

from learch.demonstrations import gpx as gpx_module
from learch.demonstrations.gpx import load_gpx, save_gpx, world_crs
from learch.demonstrations.tracks import Demo, load_geojson, save_geojson
from learch.errors import FormatError, InputError
from learch.world.world import World

ORIGIN = (499_900.0, 3_650_000.0)
"""South-west corner in UTM zone 14N (near Abilene, Texas): the map spans the zone's central
meridian, 99°W, which projects to the false easting x = 500 000 m exactly."""
T0 = dt.datetime(2024, 5, 1, 10, 0, 0, tzinfo=dt.UTC)
TO_WGS84 = pyproj.Transformer.from_crs("EPSG:32614", "EPSG:4326", always_xy=True)
TO_UTM = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32614", always_xy=True)


@pytest.fixture(scope="module")
def world():
    """200 m x 200 m at 0.5 m, georeferenced in WGS 84 / UTM zone 14N."""
    return World(elevation=np.zeros((400, 400)), origin=ORIGIN, world_id="tx", crs="EPSG:32614")


def _lonlat(x, y):
    lon, lat = TO_WGS84.transform(x, y)
    return float(lon), float(lat)


def write_gpx(path, segments, *, tracks=None, waypoints=(), routes=()):
    """A GPX file: each segment a list of ``(x, y, seconds after T0 or None)`` in UTM metres,
    one track per segment unless ``tracks`` groups them (a list of lists of segment indices)."""
    gpx = gpxpy.gpx.GPX()
    groups = tracks if tracks is not None else [[i] for i in range(len(segments))]
    for t, group in enumerate(groups):
        track = gpxpy.gpx.GPXTrack(name=f"walk {t}")
        for i in group:
            segment = gpxpy.gpx.GPXTrackSegment()
            for x, y, s in segments[i]:
                lon, lat = _lonlat(x, y)
                time = None if s is None else T0 + dt.timedelta(seconds=s)
                segment.points.append(gpxpy.gpx.GPXTrackPoint(lat, lon, time=time))
            track.segments.append(segment)
        gpx.tracks.append(track)
    for lat, lon in waypoints:
        gpx.waypoints.append(gpxpy.gpx.GPXWaypoint(lat, lon))
    for points in routes:
        route = gpxpy.gpx.GPXRoute()
        route.points = [gpxpy.gpx.GPXRoutePoint(lat, lon) for lat, lon in points]
        gpx.routes.append(route)
    Path(path).write_text(gpx.to_xml())
    return Path(path)


def _walk(x0, y0, n, step=2.0, t0=0.0, dt_s=1.0):
    return [(x0 + i * step, y0 + i * step / 2, t0 + i * dt_s) for i in range(n)]


def test_points_project_onto_the_world_crs_as_pyproj_does(world, tmp_path):
    lat0 = _lonlat(500_000.0, ORIGIN[1] + 20)[1]  # about 32.98°N
    lats = [lat0, lat0 + 0.0005, lat0 + 0.001]
    gpx = gpxpy.gpx.GPX()
    track = gpxpy.gpx.GPXTrack()
    segment = gpxpy.gpx.GPXTrackSegment()
    segment.points = [gpxpy.gpx.GPXTrackPoint(lat, -99.0) for lat in lats]
    track.segments.append(segment)
    gpx.tracks.append(track)
    path = tmp_path / "meridian.gpx"
    path.write_text(gpx.to_xml())
    (demo,), summary = load_gpx(path, world, max_gap_m=100.0)
    x, y = TO_UTM.transform([-99.0] * 3, lats)
    np.testing.assert_allclose(demo.xy, np.column_stack([x, y]), rtol=0, atol=1e-9)
    # the central meridian is the false easting; 0.0005° of latitude is about 55.4 m
    np.testing.assert_allclose(demo.xy[:, 0], 500_000.0, rtol=0, atol=1e-6)
    assert 55.0 < demo.xy[1, 1] - demo.xy[0, 1] < 56.0
    assert demo.world_id == "tx" and demo.times is None
    assert (summary.files, summary.tracks, summary.segments, summary.points) == (1, 1, 1, 3)
    assert world_crs(world).utm_zone == "14N"


def test_a_time_gap_splits_and_the_times_are_kept(world, tmp_path):
    # 6 points 1 s apart, then 31 s of silence, then 5 more: two pieces
    points = _walk(ORIGIN[0] + 10, ORIGIN[1] + 10, 6) + _walk(
        ORIGIN[0] + 22, ORIGIN[1] + 16, 5, t0=36.0
    )
    path = write_gpx(tmp_path / "t.gpx", [points])
    demos, summary = load_gpx(path, world)
    assert [len(d.xy) for d in demos] == [6, 5]
    assert (summary.time_splits, summary.distance_splits, summary.dropped) == (1, 0, ())
    expected = np.datetime64("2024-05-01T10:00:36", "us") + np.arange(5) * np.timedelta64(1, "s")
    np.testing.assert_array_equal(demos[1].times, expected)
    assert demos[0].times[0] == np.datetime64("2024-05-01T10:00:00", "us")
    # a longer time limit keeps one piece (the 2.2 m step between them is continuous)
    (one,), summary = load_gpx(path, world, max_gap_s=31.0)
    assert len(one.xy) == 11 and summary.time_splits == 0


def test_a_distance_gap_splits(world, tmp_path):
    # a 20.1 m jump, over the default limit of 3 diagonals of 4 m cells (16.97 m)
    points = _walk(ORIGIN[0] + 10, ORIGIN[1] + 10, 4) + _walk(
        ORIGIN[0] + 36, ORIGIN[1] + 13, 4, t0=4.0
    )
    path = write_gpx(tmp_path / "d.gpx", [points])
    demos, summary = load_gpx(path, world)
    assert [len(d.xy) for d in demos] == [4, 4]
    assert (summary.time_splits, summary.distance_splits) == (0, 1)
    assert summary.max_gap_m == pytest.approx(3 * np.sqrt(2) * 4)
    (one,), _ = load_gpx(path, world, max_gap_m=25.0)
    assert len(one.xy) == 8
    # a coarser grid raises the default limit with it
    assert len(load_gpx(path, world, cell_size=8.0)[0]) == 1


def test_one_point_and_motionless_pieces_are_dropped_and_reported(world, tmp_path):
    x, y = ORIGIN[0] + 50, ORIGIN[1] + 50
    points = (
        _walk(x, y, 5)  # kept
        + [(x + 100, y, 5.0)]  # 90 m away: a piece of one point
        + [(x + 20, y + 20, 6.0 + i) for i in range(3)]  # motionless: all coincide
        + _walk(x + 20, y + 60, 3, t0=100.0)  # after 91 s: kept
        + [(x + 20, y + 62, 200.0)]  # after 98 s: one point
    )
    path = write_gpx(tmp_path / "drop.gpx", [points])
    demos, summary = load_gpx(path, world)
    assert [len(d.xy) for d in demos] == [5, 3]
    assert [(d.where, d.points, d.reason) for d in summary.dropped] == [
        (f"{path}: track 0 'walk 0', segment 0, point 5", 1, "a single point"),
        (f"{path}: track 0 'walk 0', segment 0, point 6", 3, "all its points coincide"),
        (f"{path}: track 0 'walk 0', segment 0, point 12", 1, "a single point"),
    ]
    assert (summary.points, summary.demos, summary.kept_points) == (13, 2, 8)
    assert (summary.time_splits, summary.distance_splits) == (2, 2)
    text = "\n".join(summary.lines())
    assert "dropped 3 piece(s) of 5 points" in text
    assert "point 12: 1 point(s), a single point" in text


def test_segments_tracks_and_files_are_separate_pieces(world, tmp_path):
    x, y = ORIGIN[0] + 10, ORIGIN[1] + 10
    a = write_gpx(
        tmp_path / "a.gpx",
        [_walk(x, y, 3), _walk(x + 5, y, 3), _walk(x, y + 30, 2)],
        tracks=[[0, 1], [2]],
    )
    b = write_gpx(tmp_path / "b.gpx", [_walk(x, y + 60, 4)])
    demos, summary = load_gpx([a, b], world)
    assert [len(d.xy) for d in demos] == [3, 3, 2, 4]
    assert (summary.files, summary.tracks, summary.segments, summary.points) == (2, 3, 4, 12)


def test_times_are_utc_and_a_partly_timed_segment_keeps_none(world, tmp_path):
    x, y = ORIGIN[0] + 10, ORIGIN[1] + 10
    path = write_gpx(tmp_path / "p.gpx", [_walk(x, y, 3), _walk(x, y + 20, 3)])
    text = path.read_text()
    # first segment: no zone (GPX times are UTC) and a +02:00 offset; second: one time missing
    text = text.replace("2024-05-01T10:00:00Z", "2024-05-01T10:00:00", 1)
    text = text.replace("2024-05-01T10:00:01Z", "2024-05-01T12:00:01+02:00", 1)
    second = text.index("<trk>", text.index("<trk>") + 1)
    text = text[:second] + text[second:].replace("<time>2024-05-01T10:00:01Z</time>", "", 1)
    path.write_text(text)
    demos, summary = load_gpx(path, world)
    np.testing.assert_array_equal(
        demos[0].times,
        np.array(["2024-05-01T10:00:00", "2024-05-01T10:00:01", "2024-05-01T10:00:02"], "M8[us]"),
    )
    assert demos[1].times is None
    assert summary.untimed == (f"{path}: track 1 'walk 1', segment 0 (1 of 3 points have no time)",)


def _refusal(world, tmp_path, segments=None, text=None, **kw):
    path = tmp_path / "bad.gpx"
    if text is not None:
        path.write_text(text)
    else:
        write_gpx(path, segments, **kw)
    with pytest.raises(InputError) as info:
        load_gpx(path, world)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_refusals_name_the_file_track_and_point(world, tmp_path):
    x, y = ORIGIN[0] + 10, ORIGIN[1] + 10
    out = [*_walk(x, y, 3), (x + 4, y + 205, 3.0)]  # y 15 m past the northern edge
    msg = _refusal(world, tmp_path, [out])
    assert msg.startswith(f"{tmp_path / 'bad.gpx'}: track 0 'walk 0', segment 0, point 3: lat ")
    assert "15.0 m outside the map of world 'tx'" in msg and "1 of 4 points" in msg
    assert "hemisphere" not in msg  # still inside UTM zone 14N
    back = [(x, y, 0.0), (x + 1, y, 5.0), (x + 2, y, 4.0)]
    msg = _refusal(world, tmp_path, [back])
    assert "point 2: its time 2024-05-01T10:00:04" in msg and "time order" in msg
    late = write_gpx(tmp_path / "late.gpx", [_walk(x, y, 2)]).read_text()
    late = late.replace("2024-05-01T10:00:01Z", "9999-12-31T23:59:59-01:00")
    msg = _refusal(world, tmp_path, text=late)
    assert "point 1: time 9999-12-31 23:59:59-01:00 lies outside the years 1 to 9999" in msg
    msg = _refusal(world, tmp_path, [[(x, y, None)]])
    assert "no piece of the tracks has 2 or more distinct points" in msg
    msg = _refusal(world, tmp_path, [], waypoints=[(33.0, -99.0)] * 2, routes=[[(33.0, -99.0)]])
    assert "no track points to read (it holds 2 waypoint(s) and 1 route(s) of 1 point(s))" in msg
    msg = _refusal(world, tmp_path, text="<gpx version='1.1'><trk><trkseg></trkseg></trk></gpx>")
    assert "(it holds 1 empty track(s))" in msg


def test_a_track_from_the_other_hemisphere_is_named(world, tmp_path):
    # the same UTM coordinates in zone 14S: latitude -33, far south of the map
    south = pyproj.Transformer.from_crs("EPSG:32714", "EPSG:4326", always_xy=True)
    gpx = gpxpy.gpx.GPX()
    track = gpxpy.gpx.GPXTrack()
    segment = gpxpy.gpx.GPXTrackSegment()
    for i in range(3):
        lon, lat = south.transform(ORIGIN[0] + 10 + i, ORIGIN[1] + 10)
        segment.points.append(gpxpy.gpx.GPXTrackPoint(lat, lon))
    track.segments.append(segment)
    gpx.tracks.append(track)
    msg = _refusal(world, tmp_path, text=gpx.to_xml())
    assert "m outside the map of world 'tx'" in msg
    assert "outside the area of WGS 84 / UTM zone 14N (lon -102 to -96, lat 0 to 84)" in msg
    assert "another UTM zone or hemisphere?" in msg


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("<gpx><trk><trkseg><trkpt lat='1'", "not a valid GPX file (Error parsing XML"),
        ("", "not a GPX file (not valid XML)"),
        ("<kml><Document/></kml>", "the root element is <kml>, not <gpx>"),
        ("<gpx><trk><trkseg><trkpt lat='x' lon='1'/></trkseg></trk></gpx>", "not a valid GPX"),
        ("<gpx><trk><trkseg><trkpt lon='1'/></trkseg></trk></gpx>", "latitude is mandatory"),
    ],
)
def test_invalid_files_are_format_errors(world, tmp_path, text, expected):
    path = tmp_path / "bad.gpx"
    path.write_text(text)
    with pytest.raises(FormatError) as info:
        load_gpx(path, world)
    assert str(info.value).startswith(f"{path}: ") and expected in str(info.value)
    path.write_bytes(b"<gpx>\xff</gpx>")
    with pytest.raises(FormatError, match="not UTF-8"):
        load_gpx(path, world)


def test_a_file_over_the_size_limit_is_refused_unread(world, tmp_path, monkeypatch):
    path = write_gpx(tmp_path / "big.gpx", [_walk(ORIGIN[0] + 10, ORIGIN[1] + 10, 3)])
    size = path.stat().st_size
    monkeypatch.setattr(gpx_module, "MAX_GPX_BYTES", size - 1)
    with pytest.raises(InputError, match=f"big.gpx: {size} bytes, more than the .* MiB"):
        load_gpx(path, world)
    monkeypatch.setattr(gpx_module, "MAX_GPX_BYTES", size)
    assert len(load_gpx(path, world)[0]) == 1


def test_positions_off_the_earth_and_worlds_without_a_crs_are_refused(world, tmp_path):
    text = "<gpx><trk><trkseg><trkpt lat='{}' lon='-99'/></trkseg></trk></gpx>"
    for lat in ("91", "nan", "inf"):
        msg = _refusal(world, tmp_path, text=text.format(lat))
        assert "point 0: lat" in msg and "is not a position on Earth" in msg
    path = write_gpx(tmp_path / "ok.gpx", [_walk(ORIGIN[0] + 10, ORIGIN[1] + 10, 3)])
    with pytest.raises(InputError, match="world 'tx' has no crs"):
        load_gpx(path, world.replace(crs=None))
    with pytest.raises(InputError, match=r"EPSG:4326.*not a projected CRS in metres"):
        load_gpx(path, world.replace(crs="EPSG:4326"))
    with pytest.raises(InputError, match="is not a CRS pyproj knows"):
        load_gpx(path, world.replace(crs="EPSG:0"))
    with pytest.raises(InputError, match=r"missing\.gpx: file does not exist"):
        load_gpx(tmp_path / "missing.gpx", world)
    with pytest.raises(InputError, match="max_gap_s must be a number > 0 s"):
        load_gpx(path, world, max_gap_s=0)


def test_export_refuses_another_world_and_writes_names_and_times(world, tmp_path):
    xy = np.array([[ORIGIN[0] + 10, ORIGIN[1] + 10], [ORIGIN[0] + 12, ORIGIN[1] + 11]])
    times = np.array(["2024-05-01T10:00:00", "2024-05-01T10:00:01.25"], "M8[us]")
    demos = [Demo("tx", xy, times=times), Demo("tx", xy + 5)]
    out = tmp_path / "out.gpx"
    with pytest.raises(InputError, match="demonstration 0 is on world 'other'"):
        save_gpx([Demo("other", xy)], world, out)
    with pytest.raises(InputError, match="has no crs"):
        save_gpx(demos, world.replace(crs=None), out)
    assert not out.exists()
    save_gpx(demos, world, out)
    gpx = gpxpy.parse(out.read_text())
    assert [t.name for t in gpx.tracks] == ["tx demonstration 0", "tx demonstration 1"]
    first, second = (t.segments[0].points for t in gpx.tracks)
    assert first[1].time == T0 + dt.timedelta(seconds=1.25)
    assert all(p.time is None for p in second)
    lon, lat = _lonlat(*xy[0])
    assert (first[0].longitude, first[0].latitude) == pytest.approx((lon, lat), abs=1e-12)


def test_geojson_keeps_times_and_reads_files_without_them(world, tmp_path):
    xy = np.array([[ORIGIN[0] + 10, ORIGIN[1] + 10], [ORIGIN[0] + 12, ORIGIN[1] + 11]])
    times = np.array(["2024-05-01T10:00:00", "2024-05-01T10:00:00.000001"], "M8[us]")
    path = tmp_path / "d.geojson"
    save_geojson([Demo("tx", xy, times=times), Demo("tx", xy)], path)
    assert '"2024-05-01T10:00:00.000001Z"' in path.read_text()
    timed, plain = load_geojson(path, world)
    np.testing.assert_array_equal(timed.times, times)
    assert plain.times is None
    with pytest.raises(InputError, match=r"Demo.times must be a \(2,\) datetime64"):
        Demo("tx", xy, times=times[:1])
    with pytest.raises(InputError, match=r"point 1 at .* is earlier than point 0"):
        Demo("tx", xy, times=times[::-1])
    original = path.read_text()
    for bad in ("yesterday", "9999-12-31T23:59:59-01:00"):
        path.write_text(original.replace("2024-05-01T10:00:00.000001Z", bad))
        with pytest.raises(InputError, match="feature 0: property times: point 1: expected an"):
            load_geojson(path, world)


STEPS = st.lists(
    st.tuples(
        st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.integers(0, 20_000_000)
    ),  # metres, metres, microseconds
    min_size=1,
    max_size=25,
)


@settings(max_examples=25, deadline=None)
@given(start=st.tuples(st.floats(5.0, 195.0), st.floats(5.0, 195.0)), steps=STEPS)
def test_gpx_round_trip_keeps_points_and_times(world, start, steps):
    xy = np.cumsum([[0.0, 0.0]] + [[dx, dy] for dx, dy, _ in steps], axis=0) + start
    xy = np.clip(xy, 0.5, 199.5) + ORIGIN
    if np.abs(xy - xy[0]).max() < 1e-6:
        # a motionless track is not a demonstration, and the projection to longitude and
        # latitude and back moves points by up to about 1e-9 m, so a track that moves less
        # than the precision asked below (1e-6 m) may come back motionless
        return
    micros = np.cumsum([0] + [us for _, _, us in steps])
    times = np.datetime64("2024-05-01T10:00:00", "us") + micros.astype("m8[us]")
    demo = Demo("tx", xy, times=times)
    with tempfile.TemporaryDirectory() as folder:
        first = Path(folder) / "a.gpx"
        save_gpx([demo, Demo("tx", xy[::-1])], world, first)
        demos, summary = load_gpx(first, world)
        assert summary.dropped == () and summary.demos == 2
        second = Path(folder) / "b.gpx"
        save_gpx(demos, world, second)
        again, _ = load_gpx(second, world)
    for got in (demos[0], again[0]):
        assert np.abs(got.xy - xy).max() < 1e-6  # metres: far under the 1 mm asked
        np.testing.assert_array_equal(got.times, times)
    assert np.abs(again[1].xy - xy[::-1]).max() < 1e-6 and again[1].times is None
