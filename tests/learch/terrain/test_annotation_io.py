import json

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learch.errors import FormatError, InputError
from learch.fileio import save_npz
from learch.grid import cell_centers
from learch.terrain.annotate import annotate, save_annotations
from learch.terrain.annotation_io import (
    CellCodes,
    load_codes,
    polygon_mask,
    read_codes_npz,
    read_geojson,
    read_layers,
)
from learch.world.world import World

SQUARE = [[0.0, 0.0], [8.0, 0.0], [8.0, 8.0], [0.0, 8.0], [0.0, 0.0]]


def _geojson(path, *features):
    doc = {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "geometry": geometry, "properties": props}
            for geometry, props in features
        ],
    }
    path.write_text(json.dumps(doc))
    return path


def _polygon(*rings):
    return {"type": "Polygon", "coordinates": [list(map(list, r)) for r in rings]}


def test_layers_flip_north_up_rows_and_average_whole_multiples(tmp_path):
    # 2 x 3 cells; painted north-up, so the image's first row is the grid's last (north) row
    veg = np.array([[255, 0, 51], [0, 102, 255]], dtype=np.uint8)
    rub = np.array([[128, 127, 0], [0, 0, 255]], dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "veg.png"), veg)
    cv2.imwrite(str(tmp_path / "rub.tif"), rub)
    codes = read_layers(
        {"vegetation": tmp_path / "veg.png", "rubble": tmp_path / "rub.tif"}, (2, 3)
    )
    np.testing.assert_allclose(codes.vegetation, [[0.0, 0.4, 1.0], [1.0, 0.0, 0.2]])
    np.testing.assert_array_equal(codes.rubble, [[0, 0, 1], [1, 0, 0]])
    # twice the size: each cell is the mean of its 2 x 2 pixels (rubble: the mean >= 128)
    big = np.kron(veg, np.ones((2, 2), np.uint8))
    big[0, 0] = 0  # the north-west cell: (0 + 3 * 255) / 4 / 255 = 0.75
    rub_big = np.kron(rub, np.ones((2, 2), np.uint8))
    rub_big[0, 0] = 120  # mean 126 < 128: no longer rubble
    cv2.imwrite(str(tmp_path / "veg2.png"), big)
    cv2.imwrite(str(tmp_path / "rub2.png"), rub_big)
    codes = read_layers(
        {"vegetation": tmp_path / "veg2.png", "rubble": tmp_path / "rub2.png"}, (2, 3)
    )
    np.testing.assert_allclose(codes.vegetation, [[0.0, 0.4, 1.0], [0.75, 0.0, 0.2]])
    np.testing.assert_array_equal(codes.rubble, [[0, 0, 1], [0, 0, 0]])
    # a code without a layer is 0 everywhere; rock size and plant height are never given
    only = read_layers({"rubble": tmp_path / "rub.tif"}, (2, 3))
    assert not only.vegetation.any() and np.isnan(only.rock_size).all()


def test_layers_of_another_size_or_kind_are_refused(tmp_path):
    cv2.imwrite(str(tmp_path / "odd.png"), np.zeros((5, 7), np.uint8))
    with pytest.raises(InputError, match=r"7 x 5 pixels.*3 x 2 cells"):
        read_layers({"vegetation": tmp_path / "odd.png"}, (2, 3))
    cv2.imwrite(str(tmp_path / "wide.png"), np.zeros((2, 6), np.uint8))  # 1x rows, 2x cols
    with pytest.raises(InputError, match="6 x 2 pixels"):
        read_layers({"vegetation": tmp_path / "wide.png"}, (2, 3))
    cv2.imwrite(str(tmp_path / "deep.png"), np.zeros((2, 3), np.uint16))
    with pytest.raises(InputError, match="8-bit grey"):
        read_layers({"rubble": tmp_path / "deep.png"}, (2, 3))
    colour = np.zeros((2, 3, 3), np.uint8)
    colour[0, 0] = (0, 0, 255)
    cv2.imwrite(str(tmp_path / "colour.png"), colour)
    with pytest.raises(InputError, match="grey"):
        read_layers({"rubble": tmp_path / "colour.png"}, (2, 3))
    with pytest.raises(InputError, match="'slope' is not one of"):
        read_layers({"slope": tmp_path / "odd.png"}, (2, 3))
    # a grey image saved as three equal channels is grey
    cv2.imwrite(str(tmp_path / "rgb.png"), np.full((2, 3, 3), 200, np.uint8))
    assert read_layers({"rubble": tmp_path / "rgb.png"}, (2, 3)).rubble.all()


def test_polygon_mask_counts_cell_centres_with_holes():
    # 4 x 4 cells of 2 m; an 8 m square with a 2 m hole around the centre of cell (1, 1)
    hole = [[2.5, 2.5], [3.5, 2.5], [3.5, 3.5], [2.5, 3.5], [2.5, 2.5]]
    rings = [np.array(SQUARE)[:-1] - 0.5, np.array(hole)[:-1]]
    mask = polygon_mask(rings, (4, 4), 2.0)
    expect = np.array([[1, 1, 1, 1], [1, 0, 1, 1], [1, 1, 1, 1], [1, 1, 1, 1]], bool)
    np.testing.assert_array_equal(mask, expect)
    # a triangle: x + y < 6 over centres at 1, 3, 5, 7 m
    tri = np.array([[0.0, 0.0], [6.0, 0.0], [0.0, 6.0]])
    x = np.array([1.0, 3.0, 5.0, 7.0])
    np.testing.assert_array_equal(polygon_mask([tri], (4, 4), 2.0), x[None, :] + x[:, None] < 6)
    # the origin shifts the grid
    assert polygon_mask([tri + 100.0], (4, 4), 2.0, (100.0, 100.0))[0, 0]
    assert not polygon_mask([tri], (4, 4), 2.0, (100.0, 100.0)).any()


def test_geojson_features_are_laid_in_order_and_keep_what_they_do_not_set(tmp_path):
    path = _geojson(
        tmp_path / "a.geojson",
        (_polygon(SQUARE), {"vegetation": 0.6, "plant_height": 3.0}),
        # the west half: rubble added, the vegetation kept from the first feature
        (_polygon([[0, 0], [4, 0], [4, 8], [0, 8], [0, 0]]), {"rubble": True, "rock_size": 0.5}),
        # a MultiPolygon over the north-east cell and a cell off the first square
        (
            {
                "type": "MultiPolygon",
                "coordinates": [
                    [[[6, 6], [8, 6], [8, 8], [6, 8], [6, 6]]],
                    [[[8, 0], [10, 0], [10, 2], [8, 2], [8, 0]]],
                ],
            },
            {"vegetation": 0.1, "rubble": 0},
        ),
    )
    codes = read_geojson(path, (4, 5), 2.0)
    veg = np.zeros((4, 5))
    veg[:, :4] = 0.6
    veg[3, 3] = veg[0, 4] = 0.1
    np.testing.assert_array_equal(codes.vegetation, veg)
    rubble = np.zeros((4, 5))
    rubble[:, :2] = 1
    np.testing.assert_array_equal(codes.rubble, rubble)
    np.testing.assert_array_equal(np.isnan(codes.rock_size), rubble == 0)
    assert np.nanmax(codes.rock_size) == 0.5
    np.testing.assert_array_equal(np.isnan(codes.plant_height)[:, :4], False)
    assert np.isnan(codes.plant_height[:, 4]).all()


@pytest.mark.parametrize(
    ("feature", "message"),
    [
        (_polygon([[0, 0], [4, 0], [4, 4], [0, 4]]), r"feature 1: ring 0 does not close"),
        (_polygon([[0, 0], [4, 0], [0, 0]]), r"feature 1: ring 0 must hold at least 4"),
        ({"type": "LineString", "coordinates": [[0, 0], [1, 1]]}, r"feature 1: geometry must be"),
        (
            {"type": "MultiPolygon", "coordinates": [[[[0, 0], [4, 0], [4, 4], [0, 1]]]]},
            r"feature 1: polygon 0: ring 0 does not close",
        ),
    ],
)
def test_geojson_bad_geometry_names_the_feature(tmp_path, feature, message):
    path = _geojson(tmp_path / "b.geojson", (_polygon(SQUARE), {}), (feature, {"rubble": 1}))
    with pytest.raises(InputError, match=message):
        read_geojson(path, (4, 4), 2.0)


@pytest.mark.parametrize(
    ("props", "message"),
    [
        ({"vegetation": 1.5}, "vegetation must lie in"),
        ({"vegetation": "dense"}, "vegetation must be a finite number"),
        ({"rubble": 2}, "rubble must be true, false, 0 or 1"),
        ({"rock_size": 0}, "rock_size must be > 0 m"),
        ({"plant_height": -1.0}, "plant_height must be > 0 m"),
    ],
)
def test_geojson_bad_properties_name_the_feature(tmp_path, props, message):
    path = _geojson(tmp_path / "c.geojson", (_polygon(SQUARE), props))
    with pytest.raises(InputError, match=f"feature 0: property {message}"):
        read_geojson(path, (4, 4), 2.0)
    (tmp_path / "d.geojson").write_text('{"type": "Feature"}')
    with pytest.raises(FormatError, match="FeatureCollection"):
        read_geojson(tmp_path / "d.geojson", (4, 4), 2.0)


def test_npz_grids_plain_and_annotations(tmp_path):
    world = World(elevation=np.zeros((8, 16)), resolution=0.5, origin=(10.0, 20.0))
    veg = np.array([[0.0, 0.5, 1.0, 0.25], [0.1, 0.2, 0.3, 0.4]])
    save_npz(tmp_path / "plain.npz", {"vegetation": veg, "rubble": veg > 0.45}, {})
    codes = load_codes(world, 2.0, annotations=tmp_path / "plain.npz")
    np.testing.assert_array_equal(codes.vegetation, veg)
    np.testing.assert_array_equal(codes.rubble, [[0, 1, 1, 0], [0, 0, 0, 0]])
    with pytest.raises(InputError, match=r"2 x 4 cells.*grid is 1 x 2"):
        load_codes(world, 4.0, annotations=tmp_path / "plain.npz")
    save_npz(tmp_path / "short.npz", {"vegetation": veg}, {})
    with pytest.raises(FormatError, match="field rubble: missing"):
        read_codes_npz(tmp_path / "short.npz", (2, 4))
    sizes = np.full((2, 4), np.nan)
    sizes[0, 1] = -1.0
    save_npz(tmp_path / "neg.npz", {"vegetation": veg, "rubble": veg > 0, "rock_size": sizes}, {})
    with pytest.raises(InputError, match="rock_size must be > 0 m"):
        read_codes_npz(tmp_path / "neg.npz", (2, 4))

    ann = annotate(world, 2.0)
    save_annotations(ann, tmp_path / "ann.npz")
    codes = load_codes(world, 2.0, annotations=tmp_path / "ann.npz")
    assert codes.shape == (2, 4) and not codes.rubble.any()
    with pytest.raises(InputError, match="annotations of 2 m cells; the world is cut into 4 m"):
        load_codes(world, 4.0, annotations=tmp_path / "ann.npz")
    moved = World(elevation=np.zeros((8, 16)), resolution=0.5)
    with pytest.raises(InputError, match="south-west corner"):
        load_codes(moved, 2.0, annotations=tmp_path / "ann.npz")
    with pytest.raises(InputError, match="not both"):
        load_codes(world, 2.0, annotations=tmp_path / "ann.npz", layers={"rubble": "x.png"})


def test_cell_codes_check_their_ranges():
    with pytest.raises(InputError, match=r"vegetation must lie in \[0, 1\]"):
        CellCodes(vegetation=np.full((1, 1), 1.2), rubble=np.zeros((1, 1)))
    with pytest.raises(InputError, match="rubble must be 0 or 1"):
        CellCodes(vegetation=np.zeros((1, 1)), rubble=np.full((1, 1), 0.5))
    with pytest.raises(InputError, match=r"shape \(1, 1\)"):
        CellCodes(vegetation=np.zeros((1, 1)), rubble=np.zeros((1, 2)))


@settings(max_examples=60, deadline=None)
@given(
    radii=st.lists(st.floats(0.5, 9.0), min_size=3, max_size=12),
    centre=st.tuples(st.floats(-2.0, 18.0), st.floats(-2.0, 14.0)),
    turn=st.floats(0.0, 6.3),
)
def test_polygon_mask_agrees_with_matplotlib_on_star_polygons(radii, centre, turn):
    from matplotlib.path import Path

    angle = turn + np.linspace(0.0, 2 * np.pi, len(radii), endpoint=False)
    ring = np.array(centre) + np.array(radii)[:, None] * np.column_stack(
        [np.cos(angle), np.sin(angle)]
    )
    x, y = cell_centers((6, 8), 2.0, (0.3, -0.2))
    oracle = Path(ring).contains_points(np.column_stack([x.ravel(), y.ravel()])).reshape(6, 8)
    np.testing.assert_array_equal(polygon_mask([ring], (6, 8), 2.0, (0.3, -0.2)), oracle)
