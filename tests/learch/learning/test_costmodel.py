"""CostModel: both update rules by hand, round trips through the model folder, bad folders."""

from __future__ import annotations

import hashlib
import json
import math
import pickle
import struct

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from safetensors.torch import save as save_tensors

from learch.demonstrations.expert import generate_demos
from learch.errors import FormatError, InputError
from learch.learning.config import MLPConfig
from learch.learning.costmodel import (
    CONFIG_FILE,
    LOG_COST_CLIP,
    MODEL_FORMAT,
    MODEL_VERSION,
    WEIGHTS_FILE,
    CostModel,
    pack_weights,
)
from learch.learning.regressors import LinearRegressor, MLPRegressor
from learch.learning.train import FeatureMap, TrainConfig, train
from learch.terrain.features import Normalizer
from learch.world.generate import generate_world

H = 4.0
IDENTITY = Normalizer((0.0,) * 3, (1.0,) * 3, "hybrid")
LINEAR_SPEC = {"kind": "linear", "n_features": 3, "output": "linear"}
TREE_SPEC = {"kind": "tree", "n_features": 3, "output": "linear"}

# A 2×2 hybrid feature grid and a normaliser that maps it to small exact numbers:
# (f - (1, 0, 0.5)) / (2, 1, 0.25) gives x = [[0,0,0], [1,1,0]] / [[-1,1,1], [2,0,-1]].
NORM = Normalizer((1.0, 0.0, 0.5), (2.0, 1.0, 0.25), "hybrid")
RAW = np.array(
    [
        [[1.0, 0.0, 0.5], [3.0, 1.0, 0.5]],
        [[-1.0, 1.0, 0.75], [5.0, 0.0, 0.25]],
    ]
)


def _linear(weight, bias, output="linear") -> LinearRegressor:
    reg = LinearRegressor(3, output=output)
    reg.weight[:] = weight
    reg.bias = float(bias)
    return reg


def _same_weights(a: CostModel, b: CostModel) -> bool:
    wa, wb = pack_weights(a.regressors), pack_weights(b.regressors)
    return wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)


@pytest.fixture(scope="module")
def trained():
    """A real two-iteration mlp-lm model under each rule (one 48 m world, 4 demos)."""
    world = generate_world(1, size_m=48.0, kind="mixed")
    demos = generate_demos(world, 4, seed=0, cell_size=H, min_separation_m=20.0)
    fmap = FeatureMap.from_world(world, "hybrid", H)
    models = {
        rule: train(
            [fmap],
            demos,
            TrainConfig(
                rule=rule,
                regressor="mlp-lm",
                iterations=2,
                mlp=MLPConfig(hidden=(3,)),
                validation_fraction=0.0,
                patience=50,
            ),
        )
        for rule in ("paper", "exponentiated")
    }
    for model in models.values():
        assert model.n_terms >= 1
    return fmap, models


# ---------------------------------------------------------------------------- the rules by hand


def test_exponentiated_rule_by_hand_on_a_2x2_grid():
    # R_a = x0 = [[0, 1], [-1, 2]]; R_b = x1 + 2 x2 + 0.5 = [[0.5, 1.5], [3.5, -1.5]]
    a, b = _linear([1.0, 0.0, 0.0], 0.0), _linear([0.0, 1.0, 2.0], 0.5)
    model = CostModel("hybrid", NORM, "exponentiated", 2.0, [0.5, 0.25], [a, b], H)
    score = np.array([[0.125, 0.875], [0.375, 0.625]])  # 0.5 R_a + 0.25 R_b
    np.testing.assert_array_equal(model.score_normalized(NORM.apply(RAW)), score)
    np.testing.assert_allclose(model.cost(RAW), 2.0 * np.exp(score), rtol=1e-15)
    # C0 = 1 is the formulation's exp(S)
    unit = CostModel("hybrid", NORM, "exponentiated", 1.0, [0.5, 0.25], [a, b], H)
    np.testing.assert_allclose(unit.cost(RAW), np.exp(score), rtol=1e-15)
    # one term only
    np.testing.assert_allclose(
        model.truncated(1).cost(RAW), 2.0 * np.exp([[0.0, 0.5], [-0.5, 1.0]]), rtol=1e-15
    )


def test_paper_rule_by_hand_with_clipped_linear_terms():
    # logistic-output linear terms are clipped to [0, 1]:
    # R_a = [[0, 1], [0, 1]], R_b = [[0.5, 1], [1, 0]]
    a = _linear([1.0, 0.0, 0.0], 0.0, "logistic")
    b = _linear([0.0, 1.0, 2.0], 0.5, "logistic")
    model = CostModel("hybrid", NORM, "paper", 2.0, [0.5, 0.25], [a, b], H)
    np.testing.assert_array_equal(model.cost(RAW), [[2.125, 2.75], [2.25, 2.5]])
    np.testing.assert_array_equal(model.truncated(1).cost(RAW), [[2.0, 2.5], [2.0, 2.5]])
    np.testing.assert_array_equal(model.truncated(0).cost(RAW), np.full((2, 2), 2.0))


def test_paper_rule_by_hand_with_a_logistic_mlp():
    # hidden unit tanh(atanh(1/2) x0), output σ(2 ln 3 · h): x0 = 0, 1, -1 give 1/2, 3/4, 1/4
    mlp = MLPRegressor(3, output="logistic", config=MLPConfig(hidden=(1,)))
    mlp.load_state_dict(
        {
            "0.weight": torch.tensor([[math.atanh(0.5), 0.0, 0.0]], dtype=torch.float64),
            "0.bias": torch.tensor([0.0], dtype=torch.float64),
            "2.weight": torch.tensor([[2.0 * math.log(3.0)]], dtype=torch.float64),
            "2.bias": torch.tensor([0.0], dtype=torch.float64),
        }
    )
    model = CostModel("hybrid", NORM, "paper", 1.0, [2.0], [mlp], H)
    # x0 = 2: tanh(2 atanh(1/2)) = 0.8, so R = σ(1.6 ln 3) = 3^1.6 / (1 + 3^1.6)
    r11 = 3.0**1.6 / (1.0 + 3.0**1.6)
    np.testing.assert_allclose(model.cost(RAW), [[2.0, 2.5], [1.5, 1.0 + 2.0 * r11]], rtol=1e-14)
    # the same model under the exponentiated rule: C0 exp(2 R)
    expo = CostModel("hybrid", NORM, "exponentiated", 1.0, [2.0], [mlp], H)
    np.testing.assert_allclose(expo.cost(RAW), np.exp([[1.0, 1.5], [0.5, 2.0 * r11]]), rtol=1e-14)


def test_exponentiated_score_is_clipped_and_costs_stay_finite_and_positive():
    big = _linear([1.0, 0.0, 0.0], 0.0)
    model = CostModel("hybrid", IDENTITY, "exponentiated", 3.0, [1.0], [big], H)
    f = np.array([[1e6, 0.0, 0.0], [-1e6, 0.0, 0.0], [29.0, 0.0, 0.0]])
    cost = model.cost(f)
    assert cost[0] == 3.0 * math.exp(LOG_COST_CLIP)
    assert cost[1] == 3.0 * math.exp(-LOG_COST_CLIP)
    np.testing.assert_allclose(cost[2], 3.0 * math.exp(29.0), rtol=1e-15)
    assert np.isfinite(cost).all() and (cost > 0).all()


def test_cost_shapes_and_feature_checks():
    model = CostModel("hybrid", IDENTITY, "exponentiated", 1.0, [1.0], [_linear([1, 0, 0], 0)], H)
    assert model.cost(np.zeros(3)).shape == ()
    assert model.cost(np.zeros((5, 3))).shape == (5,)
    assert model.cost(np.zeros((2, 4, 3))).shape == (2, 4)
    with pytest.raises(InputError, match=r"shape \(\.\.\., 3\)"):
        model.cost(np.zeros((2, 2, 5)))
    with pytest.raises(InputError, match="NaN or infinite"):
        model.cost(np.array([[0.0, np.inf, 0.0]]))
    with pytest.raises(InputError, match="trained on feature space 'hybrid', not 'geometric'"):
        model.cost(np.zeros((2, 2, 3)), feature_space="geometric")
    model.check_feature_space("hybrid")


def test_constructor_refuses_inconsistent_parts():
    lin = _linear([1, 0, 0], 0)
    with pytest.raises(InputError, match="feature_space"):
        CostModel("satellite", IDENTITY, "paper", 1.0, [1.0], [lin], H)
    with pytest.raises(InputError, match="normalizer has 3 features"):
        CostModel("geometric5", IDENTITY, "paper", 1.0, [1.0], [lin], H)
    with pytest.raises(InputError, match="rule"):
        CostModel("hybrid", IDENTITY, "greedy", 1.0, [1.0], [lin], H)
    for c0 in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(InputError, match="c0"):
            CostModel("hybrid", IDENTITY, "paper", c0, [1.0], [lin], H)
    with pytest.raises(InputError, match="2 step sizes for 1 regressors"):
        CostModel("hybrid", IDENTITY, "paper", 1.0, [1.0, 0.5], [lin], H)
    with pytest.raises(InputError, match="regressor 0 takes 5 features"):
        CostModel("hybrid", IDENTITY, "paper", 1.0, [1.0], [LinearRegressor(5)], H)
    with pytest.raises(InputError):
        CostModel("hybrid", IDENTITY, "paper", 1.0, [1.0], [lin], 0.0)
    model = CostModel("hybrid", IDENTITY, "paper", 1.0, [1.0], [lin], H)
    for n in (-1, 2):
        with pytest.raises(InputError, match="n_terms"):
            model.truncated(n)


@pytest.mark.parametrize("eta", [math.nan, math.inf])
def test_non_finite_step_size_is_refused(eta):
    with pytest.raises(InputError, match="eta"):
        CostModel("hybrid", IDENTITY, "exponentiated", 1.0, [eta], [_linear([1, 0, 0], 0)], H)


def test_paper_rule_with_logistic_terms_stays_positive_and_negative_steps_are_refused():
    reg = _linear([1.0, 0.0, 0.0], 0.0, "logistic")
    model = CostModel("hybrid", IDENTITY, "paper", 1.0, [1.0], [reg], H)
    assert (model.cost(np.array([[2.0, 0.0, 0.0], [-2.0, 0.0, 0.0]])) > 0).all()
    with pytest.raises(InputError, match="eta"):
        CostModel("hybrid", IDENTITY, "paper", 1.0, [-1.0], [reg], H)


# ------------------------------------------------------------------------------ properties

# |R_t| <= 3 · 1 · 2 + 1 = 7, so with η_t <= 1 and up to 3 terms |S| <= 21, inside the clip
_weights = arrays(np.float64, (3,), elements=st.floats(-1.0, 1.0))
_features = arrays(np.float64, (2, 2, 3), elements=st.floats(-2.0, 2.0))


@settings(max_examples=40, deadline=None)
@given(
    w=st.lists(_weights, min_size=1, max_size=3),
    bias=st.floats(-1.0, 1.0),
    etas=st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3),
    c0=st.floats(0.1, 10.0),
    f=_features,
)
def test_terms_add_under_paper_and_multiply_under_exponentiated(w, bias, etas, c0, f):
    """paper: C - C0 = Σ_t (C_t - C0); exponentiated (|S| ≤ 21 < clip): C / C0 = Π_t C_t / C0."""
    regs = [_linear(wt, bias) for wt in w]
    etas = etas[: len(regs)]
    paper = CostModel("hybrid", IDENTITY, "paper", c0, etas, regs, H)
    expo = CostModel("hybrid", IDENTITY, "exponentiated", c0, etas, regs, H)
    alone = [
        [CostModel("hybrid", IDENTITY, r, c0, [e], [g], H) for e, g in zip(etas, regs, strict=True)]
        for r in ("paper", "exponentiated")
    ]
    np.testing.assert_allclose(
        paper.cost(f) - c0, sum(m.cost(f) - c0 for m in alone[0]), rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(
        expo.cost(f) / c0, np.prod([m.cost(f) / c0 for m in alone[1]], axis=0), rtol=1e-12
    )
    # both rules are increasing functions of the same score S
    score = paper.score_normalized(f).ravel()
    order = np.argsort(score, kind="stable")
    for model in (paper, expo):
        assert (np.diff(model.cost(f).ravel()[order]) >= 0).all()
    np.testing.assert_allclose(np.log(expo.cost(f) / c0), paper.cost(f) - c0, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    w=st.lists(_weights, min_size=1, max_size=4),
    biases=st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
    etas=st.lists(st.floats(0.0, 2.0), min_size=4, max_size=4),
    c0=st.floats(0.1, 10.0),
    f=_features,
)
def test_paper_costs_only_rise_with_each_term(w, biases, etas, c0, f):
    """With logistic terms (values in [0, 1]) and η ≥ 0, C0 ≤ C_1 ≤ C_2 ≤ ... ≤ C0 + Σ η."""
    regs = [_linear(wt, b, "logistic") for wt, b in zip(w, biases, strict=False)]
    model = CostModel("hybrid", IDENTITY, "paper", c0, etas[: len(regs)], regs, H)
    previous = np.full((2, 2), c0)
    for n in range(1, model.n_terms + 1):
        cost = model.truncated(n).cost(f)
        assert (cost >= previous).all()
        previous = cost
    assert (previous <= c0 + sum(model.etas) + 1e-12).all()
    assert np.isfinite(previous).all() and (previous > 0).all()


@settings(max_examples=40, deadline=None)
@given(
    w=_weights,
    eta=st.floats(0.0, 100.0),
    c0=st.floats(0.01, 100.0),
    f=arrays(np.float64, (4, 3), elements=st.floats(-1e6, 1e6)),
)
def test_exponentiated_costs_are_positive_finite_and_bounded(w, eta, c0, f):
    model = CostModel("hybrid", IDENTITY, "exponentiated", c0, [eta], [_linear(w, 0.0)], H)
    cost = model.cost(f)
    assert np.isfinite(cost).all() and (cost > 0).all()
    lo, hi = c0 * math.exp(-LOG_COST_CLIP), c0 * math.exp(LOG_COST_CLIP)
    assert (cost >= lo * (1 - 1e-12)).all() and (cost <= hi * (1 + 1e-12)).all()


# ------------------------------------------------------------------------------- save and load


def _hand_model() -> CostModel:
    a, b = _linear([1.0, 0.0, 0.0], 0.0), _linear([0.0, 1.0, 2.0], 0.5)
    return CostModel(
        "hybrid", NORM, "exponentiated", 2.0, [0.5, 0.25], [a, b], H, {"note": "by hand"}
    )


@pytest.mark.parametrize("rule", ["paper", "exponentiated"])
def test_trained_model_round_trips_exactly(trained, rule, tmp_path):
    fmap, models = trained
    model = models[rule]
    folder = model.save(tmp_path / "deep" / "m")  # parents are created
    assert sorted(p.name for p in folder.iterdir()) == [CONFIG_FILE, WEIGHTS_FILE]
    again = CostModel.load(folder, feature_space="hybrid")
    assert _same_weights(model, again)
    np.testing.assert_array_equal(again.cost(fmap.features), model.cost(fmap.features))
    assert again.etas == model.etas and again.rule == rule and again.c0 == model.c0
    assert again.normalizer == model.normalizer and again.cell_size == model.cell_size
    assert again.training == json.loads(json.dumps(model.training))
    assert [r.spec() for r in again.regressors] == [r.spec() for r in model.regressors]
    # saving the reloaded model gives byte-identical files
    again.save(tmp_path / "m2")
    for name in (CONFIG_FILE, WEIGHTS_FILE):
        assert (tmp_path / "m2" / name).read_bytes() == (folder / name).read_bytes()


def test_model_folder_layout_matches_the_documented_format(tmp_path):
    model = _hand_model()
    folder = model.save(tmp_path / "m")
    blob = (folder / WEIGHTS_FILE).read_bytes()
    config = json.loads((folder / CONFIG_FILE).read_text())
    assert set(config) == {
        "format", "version", "feature_space", "n_features", "normalizer", "rule", "c0", "etas",
        "cell_size", "slope_scale", "log_cost_clip", "regressors", "training", "weights_sha256",
    }  # fmt: skip
    assert config["slope_scale"] == "robot"
    assert (config["format"], config["version"]) == (MODEL_FORMAT, MODEL_VERSION)
    assert config["weights_sha256"] == hashlib.sha256(blob).hexdigest()
    assert config["feature_space"] == "hybrid" and config["n_features"] == 3
    assert config["normalizer"] == {"space": "hybrid", "mean": [1.0, 0.0, 0.5],
                                    "scale": [2.0, 1.0, 0.25]}  # fmt: skip
    assert config["etas"] == [0.5, 0.25] and config["c0"] == 2.0 and config["cell_size"] == H
    assert config["regressors"] == [LINEAR_SPEC, LINEAR_SPEC]
    assert config["training"] == {"note": "by hand"}
    # a plain safetensors file: u64 header length, a JSON header, float64 tensors "t{t:03d}.name"
    (n,) = struct.unpack("<Q", blob[:8])
    header = json.loads(blob[8 : 8 + n])
    header.pop("__metadata__", None)
    assert sorted(header) == ["t000.bias", "t000.weight", "t001.bias", "t001.weight"]
    assert {v["dtype"] for v in header.values()} == {"F64"}
    assert header["t001.weight"]["shape"] == [3]


def test_loading_never_unpickles(tmp_path, monkeypatch):
    folder = _hand_model().save(tmp_path / "m")

    def refuse(*args, **kwargs):
        raise AssertionError("pickle used while loading a cost model")

    for name in ("load", "loads", "Unpickler"):
        monkeypatch.setattr(pickle, name, refuse)
    monkeypatch.setattr(torch, "load", refuse)
    again = CostModel.load(folder)
    np.testing.assert_array_equal(again.cost(RAW), _hand_model().cost(RAW))


def test_saving_over_a_model_replaces_it_and_leaves_no_temp_files(tmp_path):
    folder = _hand_model().save(tmp_path / "m")
    other = CostModel("hybrid", NORM, "paper", 1.0, [1.0], [_linear([0, 0, 1], 0, "logistic")], H)
    other.save(folder)
    assert sorted(p.name for p in folder.iterdir()) == [CONFIG_FILE, WEIGHTS_FILE]
    again = CostModel.load(folder)
    assert again.rule == "paper" and again.n_terms == 1
    np.testing.assert_array_equal(again.cost(RAW), other.cost(RAW))


def test_a_model_with_no_terms_round_trips(tmp_path):
    empty = CostModel("geometric5", Normalizer((0.0,) * 5, (1.0,) * 5), "paper", 1.5, [], [], 2.0)
    again = CostModel.load(empty.save(tmp_path / "m"), feature_space="geometric5")
    assert again.n_terms == 0 and again.cell_size == 2.0
    np.testing.assert_array_equal(again.cost(np.ones((3, 2, 5))), np.full((3, 2), 1.5))


# ------------------------------------------------------------------------------- slope coding


def _ravine_world():
    """Two 4 m cells: a V-shaped ravine (45 degree walls) in the western, one wall the eastern."""
    from learch.world.world import World

    x = (np.arange(16) + 0.5) * 0.5
    return World(elevation=np.repeat(np.abs(x - 2.0)[None, :], 8, axis=0), resolution=0.5)


def _slope_model(scale: str) -> CostModel:
    """cost = 1 + slope (rad), exactly, under the paper rule."""
    return CostModel("hybrid", IDENTITY, "paper", 1.0, [1.0], [_linear([0, 0, 1], 0)], H,
                     slope_scale=scale)  # fmt: skip


@pytest.mark.parametrize("scale", ["robot", "cell"])
def test_the_slope_coding_round_trips_and_drives_world_cost(tmp_path, scale):
    model = _slope_model(scale)
    again = CostModel.load(model.save(tmp_path / "m"))
    assert again.slope_scale == scale and again.truncated(0).slope_scale == scale
    cost = again.world_cost(_ravine_world())
    ravine = np.pi / 4 if scale == "robot" else 0.0  # the cell's plane is level
    np.testing.assert_allclose(cost, [[1.0 + ravine, 1.0 + np.pi / 4]], atol=1e-9)


def test_a_model_file_without_a_slope_coding_loads_as_cell(saved):
    folder, config = saved
    _write_config(folder, {k: v for k, v in config.items() if k != "slope_scale"})
    assert CostModel.load(folder).slope_scale == "cell"
    for bad in ("Robot", 0, None):
        _write_config(folder, {**config, "slope_scale": bad})
        with pytest.raises(FormatError, match="field slope_scale: must be one of") as exc:
            CostModel.load(folder)
        assert str(folder) in str(exc.value)


def test_annotations_of_another_coding_are_refused():
    from learch.terrain.annotate import annotate

    world = _ravine_world()
    model = _slope_model("robot")
    np.testing.assert_array_equal(
        model.annotations_cost(annotate(world, H, slope_scale="robot")), model.world_cost(world)
    )
    with pytest.raises(InputError, match="slope coding 'robot', not 'cell'"):
        model.annotations_cost(annotate(world, H, slope_scale="cell"))
    with pytest.raises(InputError, match="4 m cells, the annotations have 2 m cells"):
        model.annotations_cost(annotate(world, 2.0, slope_scale="robot"))
    with pytest.raises(InputError, match="slope_scale must be one of robot, cell"):
        _slope_model("plane")


# --------------------------------------------------------------------------------- bad folders


@pytest.fixture
def saved(tmp_path):
    folder = _hand_model().save(tmp_path / "m")
    return folder, json.loads((folder / CONFIG_FILE).read_text())


def _write_config(folder, config):
    (folder / CONFIG_FILE).write_text(json.dumps(config))


def test_wrong_feature_space_is_refused(saved):
    folder, _ = saved
    with pytest.raises(InputError, match="trained on feature space 'hybrid', not 'geometric5'"):
        CostModel.load(folder, feature_space="geometric5")


def test_missing_folder_and_files_are_input_errors_naming_them(saved, tmp_path):
    folder, _ = saved
    with pytest.raises(InputError, match="cost model folder does not exist") as exc:
        CostModel.load(tmp_path / "nowhere")
    assert str(tmp_path / "nowhere") in str(exc.value)
    (folder / WEIGHTS_FILE).unlink()
    with pytest.raises(InputError, match="does not exist") as exc:
        CostModel.load(folder)
    assert str(folder / WEIGHTS_FILE) in str(exc.value)
    assert not isinstance(exc.value, FormatError)
    (folder / CONFIG_FILE).unlink()
    with pytest.raises(InputError, match="does not exist") as exc:
        CostModel.load(folder)
    assert str(folder / CONFIG_FILE) in str(exc.value)


@pytest.mark.parametrize(
    "tamper",
    [
        lambda b: b[:-8] + bytes(8),  # one tensor value changed
        lambda b: b[: len(b) // 2],  # truncated
        lambda b: b + b"\0",  # trailing byte
    ],
    ids=["value", "truncated", "appended"],
)
def test_tampered_weights_fail_the_digest(saved, tamper):
    folder, _ = saved
    weights = folder / WEIGHTS_FILE
    weights.write_bytes(tamper(weights.read_bytes()))
    with pytest.raises(FormatError, match="digest") as exc:
        CostModel.load(folder)
    assert str(weights) in str(exc.value) and CONFIG_FILE in str(exc.value)


def test_weights_of_another_model_fail_the_digest(saved, tmp_path):
    folder, _ = saved
    other = CostModel("hybrid", NORM, "paper", 1.0, [1.0], [_linear([0, 0, 1], 0, "logistic")], H)
    other_folder = other.save(tmp_path / "other")
    (folder / WEIGHTS_FILE).write_bytes((other_folder / WEIGHTS_FILE).read_bytes())
    with pytest.raises(FormatError, match="digest"):
        CostModel.load(folder)


def _with_weights(folder, config, tensors):
    """Replace the weights and fix the digest, so only the content is wrong."""
    blob = save_tensors(tensors)
    (folder / WEIGHTS_FILE).write_bytes(blob)
    _write_config(folder, {**config, "weights_sha256": hashlib.sha256(blob).hexdigest()})


def test_weights_that_do_not_fit_the_config_are_format_errors(saved):
    folder, config = saved
    good = pack_weights(_hand_model().regressors)
    wrong_shape = {**good, "t001.weight": torch.zeros(5, dtype=torch.float64)}
    _with_weights(folder, config, wrong_shape)
    with pytest.raises(FormatError, match="regressor 1") as exc:
        CostModel.load(folder)
    assert str(folder) in str(exc.value)
    extra = {**good, "t002.weight": torch.zeros(3, dtype=torch.float64)}
    _with_weights(folder, config, extra)
    with pytest.raises(FormatError, match="more regressors than its config lists"):
        CostModel.load(folder)
    missing = {k: v for k, v in good.items() if k != "t000.bias"}
    _with_weights(folder, config, missing)
    with pytest.raises(FormatError, match="regressor 0"):
        CostModel.load(folder)
    # garbage whose digest matches
    (folder / WEIGHTS_FILE).write_bytes(b"not safetensors")
    _write_config(
        folder, {**config, "weights_sha256": hashlib.sha256(b"not safetensors").hexdigest()}
    )
    with pytest.raises(FormatError, match="not a readable safetensors file") as exc:
        CostModel.load(folder)
    assert str(folder / WEIGHTS_FILE) in str(exc.value)


def test_config_that_is_not_json_names_the_file(saved):
    folder, _ = saved
    (folder / CONFIG_FILE).write_text("{not json")
    with pytest.raises(FormatError, match="not valid JSON") as exc:
        CostModel.load(folder)
    assert str(folder / CONFIG_FILE) in str(exc.value)
    (folder / CONFIG_FILE).write_text("[1, 2]")
    with pytest.raises(FormatError):
        CostModel.load(folder)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"format": "roughnav.world"}, r"not a roughnav cost model \(field format\)"),
        ({"version": 2}, "field version: unknown cost model version 2"),
        ({"etas": None}, "corrupt cost model config"),
        ({"rule": "greedy"}, "corrupt cost model config"),
        ({"feature_space": "geometric5"}, "corrupt cost model config"),
        ({"c0": -1.0}, "corrupt cost model config"),
        ({"cell_size": "wide"}, "corrupt cost model config"),
        ({"etas": [0.5]}, "corrupt cost model config"),
        ({"normalizer": {"mean": [0.0, 0.0, 0.0]}}, "corrupt cost model config"),
        ({"regressors": [TREE_SPEC, LINEAR_SPEC]}, "regressor 0"),
        ({"regressors": [LINEAR_SPEC]}, "more regressors"),
    ],
    ids=[
        "format", "version", "etas-null", "rule", "space", "c0", "cell-size", "etas-short",
        "normalizer", "regressor-kind", "too-few-specs",
    ],
)  # fmt: skip
def test_malformed_config_is_a_format_error_naming_the_folder(saved, change, match):
    folder, config = saved
    _write_config(folder, {**config, **change})
    with pytest.raises(FormatError, match=match) as exc:
        CostModel.load(folder)
    assert str(folder) in str(exc.value)


def test_config_without_a_required_field_is_a_format_error(saved):
    folder, config = saved
    for key in ("feature_space", "normalizer", "rule", "c0", "etas", "cell_size", "regressors"):
        _write_config(folder, {k: v for k, v in config.items() if k != key})
        with pytest.raises(FormatError, match="corrupt cost model config") as exc:
            CostModel.load(folder)
        assert key in str(exc.value)
    _write_config(folder, {k: v for k, v in config.items() if k != "weights_sha256"})
    with pytest.raises(FormatError, match="digest"):
        CostModel.load(folder)


def test_config_with_a_nan_step_size_is_refused(saved):
    folder, config = saved
    _write_config(folder, {**config, "etas": [math.nan, 0.25]})
    with pytest.raises(FormatError):
        CostModel.load(folder)
