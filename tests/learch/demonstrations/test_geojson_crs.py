import json

import numpy as np
import pytest

from learch.demonstrations.tracks import Demo, load_geojson, save_geojson
from learch.errors import FormatError, InputError
from learch.world.world import World

XY = np.array([[500001.0, 3999961.0], [500003.0, 3999962.0]])


def _world(crs):
    return World(elevation=np.zeros((8, 8)), origin=(500000.0, 3999960.0), world_id="w", crs=crs)


def test_crs_is_written_as_the_old_style_member_and_checked_on_reading(tmp_path):
    path = tmp_path / "d.geojson"
    save_geojson([Demo("w", XY)], path, crs="EPSG:32614")
    data = json.loads(path.read_text())
    assert data["crs"] == {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::32614"}}
    (demo,) = load_geojson(path, _world("EPSG:32614"))
    np.testing.assert_array_equal(demo.xy, XY)
    assert len(load_geojson(path, _world(None))) == 1  # a world without CRS: plain metres
    with pytest.raises(InputError, match="on EPSG:32614, world 'w' on EPSG:32615"):
        load_geojson(path, _world("EPSG:32615"))
    # a short EPSG name, as other tools write it, is the same CRS
    data["crs"]["properties"]["name"] = "EPSG:32615"
    path.write_text(json.dumps(data))
    assert len(load_geojson(path, _world("EPSG:32615"))) == 1
    data["crs"] = {"type": "name"}
    path.write_text(json.dumps(data))
    with pytest.raises(FormatError, match="field crs"):
        load_geojson(path)


def test_no_crs_no_member_and_wkt_kept_whole(tmp_path):
    save_geojson([Demo("w", XY)], tmp_path / "plain.geojson")
    assert "crs" not in json.loads((tmp_path / "plain.geojson").read_text())
    wkt = 'LOCAL_CS["site grid",UNIT["metre",1]]'
    save_geojson([Demo("w", XY)], tmp_path / "wkt.geojson", crs=wkt)
    assert json.loads((tmp_path / "wkt.geojson").read_text())["crs"]["properties"]["name"] == wkt
    assert len(load_geojson(tmp_path / "wkt.geojson", _world(wkt))) == 1
