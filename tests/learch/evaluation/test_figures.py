import cv2
import numpy as np
import pytest

from learch.errors import InputError
from learch.evaluation.figures import (
    cost_difference_figure,
    cost_maps_figure,
    grid_extent,
    labelled_path_map,
    normalize_cost,
    precision_figure,
    training_curves_figure,
)

EXTENT = grid_extent((6, 8), 4.0)


def _png(path):
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert img is not None and img.ndim == 3 and img.shape[2] == 3
    # Something was drawn: a figure is not one flat colour.
    assert img.std() > 5
    return img


def _cost(seed=0):
    c = np.random.default_rng(seed).uniform(1, 5, size=(6, 8))
    c[2, 3] = np.inf
    return c


def test_grid_extent_and_normalize():
    assert EXTENT == (0.0, 32.0, 0.0, 24.0)
    n = normalize_cost(_cost())
    assert np.isnan(n[2, 3]) and np.nanmin(n) == 0.0 and np.nanmax(n) == 1.0
    assert np.all(normalize_cost(np.full((2, 2), 3.0)) == 0.0)
    assert np.all(np.isnan(normalize_cost(np.full((2, 2), np.inf))))


def test_cost_maps_figure_writes_a_wide_png(tmp_path):
    aerial = np.random.default_rng(1).integers(0, 255, size=(48, 64, 3), dtype=np.uint8)
    path = [[2.0, 2.0], [14.0, 10.0], [30.0, 22.0]]
    out = tmp_path / "fig1.png"
    cost_maps_figure(
        out,
        {"hybrid": _cost(0), "geometric": _cost(1), "true": _cost(2)},
        EXTENT,
        aerial=aerial,
        paths={"example": path, "planned": path},
        title="t",
    )
    img = _png(out)
    assert img.shape[1] > 2.5 * img.shape[0]  # four panels side by side
    assert not list(tmp_path.glob(".*tmp"))


def test_cost_difference_is_centred_and_returned(tmp_path):
    g, h = _cost(0), _cost(0)
    diff = cost_difference_figure(tmp_path / "fig2.png", g, h, EXTENT)
    _png(tmp_path / "fig2.png")
    assert np.isnan(diff[2, 3]) and np.nanmax(np.abs(diff)) == 0.0
    with pytest.raises(InputError, match="one shape"):
        cost_difference_figure(tmp_path / "x.png", g, h[:, :3], EXTENT)
    assert not (tmp_path / "x.png").exists()


def test_precision_figure(tmp_path):
    rng = np.random.default_rng(0)
    table = {
        name: {
            "mismatch": rng.integers(0, 20, size=30).tolist(),
            "precision": rng.uniform(size=30).tolist(),
        }
        for name in ("hybrid", "geometric")
    }
    table["hybrid"]["precision"][3] = None
    precision_figure(tmp_path / "fig3.png", table)
    img = _png(tmp_path / "fig3.png")
    assert img.shape[0] > 400
    with pytest.raises(InputError, match="mismatch"):
        precision_figure(tmp_path / "y.png", {"m": {"precision": [1.0]}})


def test_training_curves_and_labelled_path_map(tmp_path):
    log = [{"objective": 10.0 / (i + 1), "val_precision": 0.1 * i} for i in range(8)]
    training_curves_figure(tmp_path / "train.png", {"hybrid": log, "geometric": log[:5]})
    _png(tmp_path / "train.png")
    paths = [np.array([[2.0, 2.0], [20.0, 20.0]]), np.array([[4.0, 20.0], [30.0, 2.0]])]
    colours = {"reached": "#00ff00", "flipped": "#ff0000", "stuck": "#ffaa00"}
    labelled_path_map(tmp_path / "v.png", _cost(), EXTENT, paths, ["reached", "flipped"], colours)
    _png(tmp_path / "v.png")
    with pytest.raises(InputError, match="no colour"):
        labelled_path_map(
            tmp_path / "w.png", _cost(), EXTENT, paths, ["reached", "melted"], colours
        )
    with pytest.raises(InputError, match="extent"):
        labelled_path_map(
            tmp_path / "w.png", _cost(), (0, 0, 0, 1), paths, ["reached", "stuck"], colours
        )
    assert not (tmp_path / "w.png").exists()
