import warnings

import numpy as np
import pyproj
import pytest
import rasterio
from rasterio.errors import NotGeoreferencedWarning
from rasterio.transform import Affine

from learch.errors import FormatError, InputError
from learch.world.aerial import aerial_image, import_aerial
from learch.world.dem import import_heightmap, read_source
from learch.world.geotiff import crs_label, fill_nodata, utm_crs
from learch.world.world import World, load_world, save_world

TAN10 = np.tan(np.radians(10.0))
WEST, NORTH = 500000.0, 4000000.0


def from_origin(west, north, xsize, ysize):
    """A north-up transform (rasterio's own helper warns on newer affine versions)."""
    return Affine(xsize, 0.0, west, 0.0, -ysize, north)


def write_tif(path, bands, crs="EPSG:32614", transform=None, nodata=None):
    """Write ``bands`` ((H, W) or (B, H, W), raster order: row 0 north) as a GeoTIFF."""
    bands = np.asarray(bands)
    if bands.ndim == 2:
        bands = bands[None]
    count, height, width = bands.shape
    profile = {
        "driver": "GTiff",
        "height": height,
        "width": width,
        "count": count,
        "dtype": bands.dtype.name,
    }
    if crs is not None:
        profile["crs"] = crs
    if transform is not None:
        profile["transform"] = transform
    if nodata is not None:
        profile["nodata"] = nodata
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        with rasterio.open(path, "w", **profile) as ds:
            ds.write(bands)
    return path


def sample_slope_deg(world):
    gy, gx = np.gradient(world.elevation, world.resolution)
    return np.degrees(np.arctan(np.hypot(gx, gy))), np.degrees(np.arctan2(gy, gx))


def ramp_utm(tmp_path, name="ramp.tif", rows=60, cols=80):
    """A 10 deg ramp rising eastwards, 1 m pixels, north-west corner (WEST, NORTH)."""
    x = np.arange(cols) + 0.5
    z = (TAN10 * np.broadcast_to(x, (rows, cols))).astype(np.float32)
    return write_tif(tmp_path / name, z, transform=from_origin(WEST, NORTH, 1.0, 1.0))


def test_utm_ramp_keeps_its_slope_origin_and_crs(tmp_path):
    path = ramp_utm(tmp_path)
    world = import_heightmap(path, resolution=0.5)
    assert world.crs == "EPSG:32614"
    assert world.origin == (WEST, NORTH - 60.0)  # the south-west corner of the file
    assert world.shape == (120, 160) and world.bounds == (WEST, NORTH - 60, WEST + 80, NORTH)
    slope, aspect = sample_slope_deg(world)
    inner = (slice(2, -2), slice(2, -2))  # the edges clamp the interpolation
    np.testing.assert_allclose(slope[inner], 10.0, atol=0.1)
    np.testing.assert_allclose(aspect[inner], 0.0, atol=0.1)  # rising to the east
    # the georeference gives the pixel size: the same value is accepted, another refused
    assert import_heightmap(path, resolution=1.0, pixel_size=1.0).shape == (60, 80)
    with pytest.raises(InputError, match=r"pixel_size.*disagrees with the file's georeference"):
        import_heightmap(path, pixel_size=0.5)
    with pytest.raises(InputError, match=r"origin.*disagrees"):
        import_heightmap(path, origin=(0.0, 0.0))
    assert import_heightmap(path, origin=(WEST, NORTH - 60.0)).origin == world.origin
    steep = import_heightmap(path, resolution=1.0, vertical_scale=2.0)
    slope, _ = sample_slope_deg(steep)
    np.testing.assert_allclose(slope[inner], np.degrees(np.arctan(2 * TAN10)), atol=0.1)


def test_geographic_ramp_is_projected_to_utm_keeping_its_slope(tmp_path):
    rows, cols, step = 60, 80, 1e-5  # degrees, about 0.9 x 1.1 m at 35 N
    lon0, lat1 = -99.0, 35.001
    lon, lat = np.meshgrid(
        lon0 + (np.arange(cols) + 0.5) * step, lat1 - (np.arange(rows) + 0.5) * step
    )
    x, y = pyproj.Transformer.from_crs(4326, 32614, always_xy=True).transform(lon, lat)
    phi = np.radians(30.0)  # a ramp rising towards 30 deg north of east, 10 deg steep
    z = TAN10 * ((x - x.min()) * np.cos(phi) + (y - y.min()) * np.sin(phi))
    path = write_tif(
        tmp_path / "geo.tif", z, crs="EPSG:4326", transform=from_origin(lon0, lat1, step, step)
    )
    source = read_source(path)
    assert source.projected and source.crs == "EPSG:32614"
    dx, dy = source.spacing
    assert dx == pytest.approx(0.91, abs=0.01) and dy == pytest.approx(1.11, abs=0.01)
    world = import_heightmap(path, resolution=0.5)
    assert world.crs == "EPSG:32614"
    # inside the file's footprint, by less than two pixels on each side
    x0, y0, x1, y1 = world.bounds
    assert x.min() - 0.5 < x0 < x.min() + 2 and y.min() - 0.6 < y0 < y.min() + 2
    assert x.max() - 2 < x1 < x.max() + 0.5 and y.max() - 2 < y1 < y.max() + 0.6
    slope, aspect = sample_slope_deg(world)
    inner = (slice(3, -3), slice(3, -3))
    np.testing.assert_allclose(slope[inner], 10.0, atol=0.1)
    np.testing.assert_allclose(aspect[inner], 30.0, atol=0.5)
    with pytest.raises(InputError, match="drop --pixel-size"):
        import_heightmap(path, pixel_size=1.0)


def test_raster_rows_become_grid_rows_whatever_their_direction(tmp_path):
    north_up = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])  # row 0 north
    path = write_tif(tmp_path / "n.tif", north_up, transform=from_origin(10.0, 20.0, 1.0, 1.0))
    world = import_heightmap(path, resolution=1.0)
    assert world.elevation.tolist() == [[4.0, 5.0, 6.0], [1.0, 2.0, 3.0]]
    assert world.origin == (10.0, 18.0)
    # the same ground stored south-up (e > 0), from its south-west corner
    south_up = Affine(1.0, 0.0, 10.0, 0.0, 1.0, 18.0)
    path = write_tif(tmp_path / "s.tif", north_up[::-1].copy(), transform=south_up)
    again = import_heightmap(path, resolution=1.0)
    assert again.elevation.tolist() == world.elevation.tolist() and again.origin == (10.0, 18.0)


def test_bad_geotiffs_are_refused(tmp_path):
    z = np.zeros((4, 5), np.float32)
    rotated = Affine(1.0, 0.2, WEST, 0.1, -1.0, NORTH)
    with pytest.raises(InputError, match="rotated or sheared"):
        import_heightmap(write_tif(tmp_path / "r.tif", z, transform=rotated))
    rgb = np.zeros((3, 4, 5), np.uint8)
    with pytest.raises(FormatError, match="a DEM has one band, got 3"):
        import_heightmap(write_tif(tmp_path / "rgb.tif", rgb, transform=from_origin(0, 4, 1, 1)))
    # no georeference: the pixels are read, the scale must be given
    rows = np.arange(4, dtype=np.float32)[:, None].repeat(5, axis=1)  # row 0 north
    plain = write_tif(tmp_path / "plain.tif", rows, crs=None, nodata=-9999.0)
    with pytest.raises(InputError, match="--pixel-size"):
        import_heightmap(plain)
    world = import_heightmap(plain, resolution=1.0, pixel_size=1.0)
    assert world.crs is None and world.origin == (0.0, 0.0)
    assert world.elevation[:, 0].tolist() == [3.0, 2.0, 1.0, 0.0]  # as an image: flipped


def test_nodata_is_refused_or_filled_from_the_nearest_valid_pixel(tmp_path):
    z = np.array([[1.0, 2.0, 3.0], [4.0, -9999.0, 6.0], [7.0, 8.0, np.nan]], np.float32)
    path = write_tif(tmp_path / "holes.tif", z, transform=from_origin(0, 3, 1, 1), nodata=-9999.0)
    with pytest.raises(InputError, match="2 nodata pixels \\(of 9\\)"):
        import_heightmap(path, resolution=1.0)
    world = import_heightmap(path, resolution=1.0, nodata="fill")
    filled = world.elevation[::-1]  # raster order again
    assert filled[0].tolist() == [1.0, 2.0, 3.0] and filled[2, :2].tolist() == [7.0, 8.0]
    assert filled[1, 1] in (2.0, 4.0, 6.0, 8.0)  # one of its four nearest neighbours
    assert filled[2, 2] in (6.0, 8.0)
    with pytest.raises(InputError, match="nodata must be one of"):
        import_heightmap(path, nodata="zero")
    hole = np.isnan([[np.nan, 5.0, np.nan, np.nan]])
    assert fill_nodata(np.array([[0.0, 5.0, 0.0, 9.0]]), hole, "fill").tolist() == [[5.0] * 4]


def test_names_of_crs():
    assert utm_crs(-99.0, 35.0) == "EPSG:32614" and utm_crs(3.0, -1.0) == "EPSG:32731"
    with pytest.raises(InputError, match="UTM"):
        utm_crs(10.0, 85.0)
    assert crs_label("EPSG:4326") == "EPSG:4326"


def aerial_tif(tmp_path, pixel=0.25, pad=4.0, crs="EPSG:32614", name="aerial.tif"):
    """An RGB image over the ramp of :func:`ramp_utm` and ``pad`` m around it: red west of
    x = WEST + 40, green north of y = NORTH - 30."""
    width, height = 80 + 2 * pad, 60 + 2 * pad
    cols, rows = int(width / pixel), int(height / pixel)
    x = WEST - pad + (np.arange(cols) + 0.5) * pixel
    y = NORTH + pad - (np.arange(rows) + 0.5) * pixel
    rgb = np.zeros((3, rows, cols), np.uint8)
    rgb[0] = np.where(x < WEST + 40, 200, 20)[None, :]
    rgb[1] = np.where(y > NORTH - 30, 220, 30)[:, None]
    rgb[2] = 90
    transform = from_origin(WEST - pad, NORTH + pad, pixel, pixel)
    return write_tif(tmp_path / name, rgb, crs=crs, transform=transform)


def test_geotiff_aerial_is_resampled_onto_the_world(tmp_path):
    dem = ramp_utm(tmp_path)
    world = import_heightmap(dem, resolution=0.5, aerial=aerial_tif(tmp_path))
    assert world.aerial.shape == (240, 320, 3) and world.aerial_pixels_per_sample == 2
    red, green = world.aerial[..., 0].astype(int), world.aerial[..., 1].astype(int)
    # grid order: row 0 south; pixels of 0.25 m from the world's south-west corner
    assert np.all(red[:, :155] == 200) and np.all(red[:, 165:] == 20)
    assert np.all(green[:115] == 30) and np.all(green[125:] == 220)
    assert np.all(world.aerial[..., 2] == 90)
    north_up = aerial_image(world)
    assert np.array_equal(north_up, world.aerial[::-1])
    # kept through a file and cut exactly by a crop
    save_world(world, tmp_path / "w.npz")
    again = load_world(tmp_path / "w.npz")
    assert np.array_equal(again.aerial, world.aerial) and again.crs == "EPSG:32614"
    crop = world.crop(WEST + 10, NORTH - 50, WEST + 20, NORTH - 45)
    assert crop.shape == (10, 20) and crop.aerial.shape == (20, 40, 3)
    np.testing.assert_array_equal(crop.aerial, world.aerial[40:60, 40:80])
    coarse = import_heightmap(dem, resolution=1.0, aerial=tmp_path / "aerial.tif")
    assert coarse.aerial_pixels_per_sample == 4


def test_aerial_on_another_crs_or_extent_is_refused(tmp_path):
    dem = ramp_utm(tmp_path)
    other = aerial_tif(tmp_path, crs="EPSG:32615", name="other.tif")
    with pytest.raises(InputError, match="EPSG:32615, the DEM on EPSG:32614"):
        import_heightmap(dem, aerial=other)
    small = aerial_tif(tmp_path, pad=-5.0, name="small.tif")
    with pytest.raises(InputError, match="not the whole world"):
        import_heightmap(dem, aerial=small)


def test_plain_aerial_image_covers_the_dem_extent(tmp_path):
    import cv2

    dem = ramp_utm(tmp_path)  # 80 x 60 m
    bgr = np.zeros((300, 400, 3), np.uint8)  # 0.2 m pixels, row 0 north
    bgr[:150, :, 2] = 255  # the northern half red
    bgr[:, :200, 0] = 255  # the western half blue
    cv2.imwrite(str(tmp_path / "photo.png"), bgr)
    world = import_heightmap(dem, resolution=0.5, aerial=tmp_path / "photo.png")
    assert world.aerial_pixels_per_sample == 2 and world.aerial.shape == (240, 320, 3)
    rgb = world.aerial.astype(int)
    assert np.all(rgb[:118, :, 0] == 0) and np.all(rgb[122:, :, 0] == 255)  # north red
    assert np.all(rgb[:, :158, 2] == 255) and np.all(rgb[:, 162:, 2] == 0)  # west blue
    # A window's world takes its piece of the image of the whole DEM: the north-west quarter.
    window = (WEST, NORTH - 30.0, WEST + 40.0, NORTH)
    piece = import_heightmap(dem, resolution=0.5, aerial=tmp_path / "photo.png", window=window)
    assert piece.origin == (WEST, NORTH - 30.0) and piece.aerial.shape == (120, 160, 3)
    assert np.abs(piece.aerial.astype(int) - rgb[120:, :160]).max() <= 1
    cv2.imwrite(str(tmp_path / "square.png"), np.zeros((400, 400, 3), np.uint8))
    with pytest.raises(InputError, match="cannot cover the DEM's 80 x 60 m"):
        import_heightmap(dem, aerial=tmp_path / "square.png")
    w = World(elevation=np.zeros((2, 2)))
    direct = import_aerial(w, tmp_path / "square.png", (0.0, 0.0, 1.0, 1.0))
    assert direct.aerial.shape == (400, 400, 3)  # p = 200, within MAX_STORED_PIXELS


def test_world_checks_its_aerial_image():
    w = World(elevation=np.zeros((2, 3)))
    assert w.aerial is None and w.aerial_pixels_per_sample == 0
    with pytest.raises(InputError, match="uint8"):
        w.replace(aerial=np.zeros((2, 3, 3)))
    with pytest.raises(InputError, match="whole p"):
        w.replace(aerial=np.zeros((4, 5, 3), np.uint8))
    image = np.zeros((6, 9, 3), np.uint8)
    stored = w.replace(aerial=image)
    assert stored.aerial_pixels_per_sample == 3 and not stored.aerial.flags.writeable


def test_geographic_aerial_follows_its_geographic_dem_to_utm(tmp_path):
    step, lon0, lat1 = 1e-5, -99.0, 35.001
    dem = write_tif(
        tmp_path / "geo.tif",
        np.zeros((60, 80)),
        crs="EPSG:4326",
        transform=from_origin(lon0, lat1, step, step),
    )
    # 4x finer, a pixel wider on each side; red west of the DEM's middle meridian
    fine = step / 4
    cols, rows = 80 * 4 + 8, 60 * 4 + 8
    lon = lon0 - 4 * fine + (np.arange(cols) + 0.5) * fine
    rgb = np.zeros((3, rows, cols), np.uint8)
    rgb[0] = np.where(lon < lon0 + 40 * step, 250, 10)[None, :]
    transform = from_origin(lon0 - 4 * fine, lat1 + 4 * fine, fine, fine)
    aerial = write_tif(tmp_path / "a.tif", rgb, crs="EPSG:4326", transform=transform)
    world = import_heightmap(dem, resolution=0.5, aerial=aerial)
    assert world.crs == "EPSG:32614" and world.aerial_pixels_per_sample == 2
    middle = pyproj.Transformer.from_crs(4326, 32614, always_xy=True).transform(
        lon0 + 40 * step, lat1 - 30 * step
    )[0]
    x = world.origin[0] + (np.arange(world.aerial.shape[1]) + 0.5) * 0.25
    red = world.aerial[..., 0]
    assert np.all(red[:, x < middle - 0.5] == 250) and np.all(red[:, x > middle + 0.5] == 10)
