"""Point clouds: LAS 1.4 round trips, a user's file without hit classes, the map's gate."""

import numpy as np
import pytest

from learch.errors import FormatError, InputError
from learch.terrain.pointcloud import (
    HIT_GROUND,
    HIT_PLANT,
    HIT_ROCK,
    LAS_UNCLASSIFIED,
    PointCloud,
    check_cloud,
    load_las,
    same_crs,
    save_las,
)
from learch.world.world import World

laspy = pytest.importorskip("laspy")
pytest.importorskip("pyproj")
ORIGIN = (499_900.0, 3_650_000.0)


def _cloud(crs=None):
    rng = np.random.default_rng(1)
    xyz = np.column_stack(
        [
            ORIGIN[0] + rng.uniform(0, 8, 50),
            ORIGIN[1] + rng.uniform(0, 8, 50),
            rng.normal(300, 2, 50),
        ]
    )
    hit = rng.choice([HIT_GROUND, HIT_ROCK, HIT_PLANT], 50).astype(np.uint8)
    return PointCloud(xyz, hit, crs)


def test_las_round_trip_keeps_points_hits_and_crs(tmp_path):
    cloud = _cloud("EPSG:32614")
    save_las(cloud, tmp_path / "c.las")
    back = load_las(tmp_path / "c.las")
    np.testing.assert_allclose(back.xyz, cloud.xyz, atol=0.0005 + 1e-9)
    np.testing.assert_array_equal(back.hit, cloud.hit)
    assert same_crs(back.crs, "EPSG:32614", "c.las")
    las = laspy.read(tmp_path / "c.las")
    assert str(las.header.version) == "1.4" and las.header.point_format.id == 6
    assert np.all(np.asarray(las.classification) == LAS_UNCLASSIFIED)


def test_a_file_without_the_hit_dimension_reads_as_unknown(tmp_path):
    header = laspy.LasHeader(point_format=3, version="1.2")
    las = laspy.LasData(header)
    las.x, las.y, las.z = np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0])
    las.write(tmp_path / "user.las")
    back = load_las(tmp_path / "user.las")
    assert back.hit.tolist() == [0, 0] and back.crs is None
    np.testing.assert_allclose(back.xyz[:, 2], [5.0, 6.0])


def test_bad_files_are_refused(tmp_path):
    (tmp_path / "junk.las").write_bytes(b"LASF not really")
    with pytest.raises(FormatError, match=r"junk\.las: not a readable LAS/LAZ file"):
        load_las(tmp_path / "junk.las")
    with pytest.raises(InputError, match="no such file"):
        load_las(tmp_path / "missing.las")


def test_check_cloud_keeps_the_points_over_the_map():
    world = World(np.zeros((8, 8)), resolution=0.5, origin=ORIGIN, crs="EPSG:32614")
    cloud = _cloud("EPSG:32614")
    kept = check_cloud(cloud, world, 4)
    assert len(kept) == int(np.sum((cloud.xyz[:, :2] < np.add(ORIGIN, 4.0)).all(axis=1)))
    assert len(check_cloud(_cloud(None), world, 4)) == len(kept)  # no CRS: the world's
    with pytest.raises(InputError, match="not the world's"):
        check_cloud(_cloud("EPSG:32714"), world, 4)
    with pytest.raises(InputError, match="fewer than the 1000"):
        check_cloud(cloud, world, 1000)


def test_point_cloud_checks_its_arrays():
    with pytest.raises(InputError, match=r"shape \(N, 3\)"):
        PointCloud(np.zeros((3, 2)))
    with pytest.raises(InputError, match="finite"):
        PointCloud(np.full((1, 3), np.nan))
    with pytest.raises(InputError, match="hit must hold"):
        PointCloud(np.zeros((1, 3)), np.array([7]))


def test_a_wide_cloud_gets_a_coarser_quantum(tmp_path):
    xyz = np.array([[0.0, 0.0, 0.0], [5000.0, 1.0, 2.0], [1234.5678, 2.0, 3.0]])
    save_las(PointCloud(xyz), tmp_path / "wide.las")
    assert laspy.read(tmp_path / "wide.las").header.scales.tolist() == [0.01] * 3
    np.testing.assert_allclose(load_las(tmp_path / "wide.las").xyz, xyz, atol=0.005 + 1e-9)
