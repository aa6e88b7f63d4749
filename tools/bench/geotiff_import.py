"""Benchmark of ``roughnav world import`` on a large GeoTIFF, beside plain rasterio + scipy.

Writes a seeded fractal terrain (spectral synthesis, amplitude ~ 1 / f^1.8, scaled to 0-150 m)
as a float32 GeoTIFF of ``--size`` x ``--size`` pixels of 1 m on EPSG:32614 into a temporary
folder, then times, side by side in one process and in turn (interleaved):

- ``import``: :func:`learch.world.dem.import_heightmap` (open, georeference, nodata check,
  resample, the checked :class:`World`);
- ``read``: its read alone, :func:`learch.world.dem.read_source`;
- ``reference``: ``rasterio.open(path).read(1)`` then ``scipy.ndimage.zoom(z, 1 / r, order=1)``,
  the plain peer, which knows no georeference, no nodata and no limits;

at each import resolution ``r`` of ``--resolutions``, and checks that the two grids agree.
The default size, 4000 x 4000 pixels, cannot be imported at 0.5 m: that makes 8000 x 8000
samples, over :data:`learch.checks.MAX_IMPORT_SAMPLES` (4096 x 4096), which the import refuses;
1 m (4000 x 4000 samples) and 2 m are what the limits allow.

Run: ``python tools/bench/geotiff_import.py [--quick] [--out FILE.json]`` (default
``tools/bench/results/geotiff_import.json``). It prints the ratios and writes JSON.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE) in sys.path:  # this folder's names must not shadow the packages
    sys.path.remove(str(HERE))

from learch.checks import MAX_IMPORT_SAMPLES
from learch.fileio import write_json
from learch.world.dem import import_heightmap, read_source

ORIGIN = (500000.0, 4000000.0)
"""North-west corner of the file, EPSG:32614 metres."""


def fractal_terrain(n: int, seed: int) -> np.ndarray:
    """An ``(n, n)`` float32 terrain, 0-150 m: seeded noise shaped to amplitude ~ 1 / f^1.8."""
    rng = np.random.default_rng(seed)
    f = np.hypot(*np.meshgrid(np.fft.fftfreq(n), np.fft.rfftfreq(n), indexing="ij"))
    f[0, 0] = 1.0
    spectrum = (rng.standard_normal(f.shape) + 1j * rng.standard_normal(f.shape)) / f**1.8
    spectrum[0, 0] = 0.0
    z = np.fft.irfft2(spectrum, s=(n, n))
    z = (z - z.min()) / (z.max() - z.min()) * 150.0
    return z.astype(np.float32)


def write_geotiff(path: Path, z: np.ndarray) -> None:
    import rasterio
    from rasterio.transform import Affine

    profile = {
        "driver": "GTiff",
        "height": z.shape[0],
        "width": z.shape[1],
        "count": 1,
        "dtype": "float32",
        "crs": "EPSG:32614",
        "transform": Affine(1.0, 0.0, ORIGIN[0], 0.0, -1.0, ORIGIN[1]),
        "tiled": True,
    }
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(z, 1)


def reference(path: Path, resolution: float) -> np.ndarray:
    """The plain peer: read the band, zoom it bilinearly (row 0 north, as read)."""
    import rasterio
    from scipy import ndimage

    with rasterio.open(path) as ds:
        z = ds.read(1)
    return ndimage.zoom(z, 1.0 / resolution, order=1)


def interleaved(fns: dict, repeats: int) -> dict:
    """Median seconds of each callable, run in turn so that load hits all alike."""
    for fn in fns.values():  # warm-up (imports, file cache)
        fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {name: statistics.median(t) for name, t in times.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a 1000 x 1000 file (a smoke run)")
    parser.add_argument("--size", type=int, default=4000, help="pixels along each side (4000)")
    parser.add_argument("--resolutions", default="1,2", help="import resolutions, m (1,2)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=HERE / "results" / "geotiff_import.json")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    import rasterio
    import scipy

    n = 1000 if args.quick else args.size
    resolutions = [float(r) for r in args.resolutions.split(",")]
    result = {
        "machine": {
            "cpus": os.cpu_count(),
            "machine": platform.machine(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "rasterio": rasterio.__version__,
            "gdal": rasterio.__gdal_version__,
            "load_average_at_start": os.getloadavg(),
        },
        "file": {"pixels": [n, n], "pixel_m": 1.0, "dtype": "float32", "crs": "EPSG:32614"},
        "max_import_samples": MAX_IMPORT_SAMPLES,
        "runs": [],
    }
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "terrain.tif"
        t0 = time.perf_counter()
        write_geotiff(path, fractal_terrain(n, args.seed))
        result["file"]["write_s"] = time.perf_counter() - t0
        result["file"]["bytes"] = path.stat().st_size
        for r in resolutions:
            samples = (n / r) ** 2
            if samples > MAX_IMPORT_SAMPLES:
                print(
                    f"resolution {r:g} m: {n / r:.0f}^2 samples, over MAX_IMPORT_SAMPLES; skipped"
                )
                result["runs"].append({"resolution_m": r, "skipped": "over MAX_IMPORT_SAMPLES"})
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                times = interleaved(
                    {
                        "import": lambda r=r: import_heightmap(path, resolution=r),
                        "read": lambda: read_source(path),
                        "reference": lambda r=r: reference(path, r),
                    },
                    args.repeats,
                )
                world = import_heightmap(path, resolution=r)
                ref = reference(path, r)[::-1]
            rows = min(world.shape[0], ref.shape[0])
            cols = min(world.shape[1], ref.shape[1])
            # Interior only: zoom aligns the corner samples, the import the sample centres.
            diff = np.abs(world.elevation[:rows, :cols] - ref[:rows, :cols])[4:-4, 4:-4]
            run = {
                "resolution_m": r,
                "samples": list(world.shape),
                "origin": list(world.origin),
                "crs": world.crs,
                "seconds": times,
                "import_over_reference": times["import"] / times["reference"],
                "read_share_of_import": times["read"] / times["import"],
                "median_abs_difference_m": float(np.median(diff)),
            }
            result["runs"].append(run)
            print(
                f"resolution {r:g} m: {world.shape[1]} x {world.shape[0]} samples; import "
                f"{times['import']:.2f} s (read {times['read']:.2f} s), reference "
                f"{times['reference']:.2f} s, import / reference "
                f"{run['import_over_reference']:.2f}; "
                f"median |difference| {run['median_abs_difference_m']:.2g} m"
            )
    result["machine"]["load_average_at_end"] = os.getloadavg()
    result["wall_s"] = time.perf_counter() - start
    print(f"the whole benchmark: {result['wall_s']:.1f} s")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, result)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
