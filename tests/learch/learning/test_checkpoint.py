"""Training checkpoints: exact round trips, refusal of other runs, corrupt files, atomic writes."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os

import pytest
import torch
from safetensors import safe_open
from safetensors.torch import save as save_tensors

import learch.learning.checkpoint as checkpoint_module
from learch.errors import FormatError, InputError
from learch.learning.checkpoint import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    FREE_SETTINGS,
    TrainState,
    read_checkpoint,
    write_checkpoint,
)
from learch.learning.config import MLPConfig, TrainConfig
from learch.learning.costmodel import pack_weights
from learch.learning.regressors import LinearRegressor, MLPRegressor
from learch.terrain.features import Normalizer

DIGEST = "ab" * 32
CONFIG = TrainConfig(regressor="mlp-lm", mlp=MLPConfig(hidden=(3, 2)), iterations=9).to_dict()
NORM = Normalizer((0.1, 0.2, 1.0 / 3.0), (1.5, 1.0, 0.7), "hybrid")


def _state() -> TrainState:
    mlp = MLPRegressor(3, output="logistic", config=MLPConfig(hidden=(3, 2)), seed=7)
    lin = LinearRegressor(3, output="logistic")
    lin.weight[:] = [0.1, -1.0 / 3.0, 2.5e-17]
    lin.bias = math.pi
    history = [
        {"iteration": 1, "objective": 12.5, "val_precision_within_one": 0.1 + 0.2, "note": None},
        {"iteration": 2, "objective": 1.0 / 3.0, "val_precision_within_one": 0.7, "seconds": 0.02},
    ]
    return TrainState(
        iteration=2,
        etas=[1.0, 1.0 / math.sqrt(2.0)],
        regressors=[mlp, lin],
        history=history,
        best_iteration=2,
        best_score=0.7000000000000001,
        stale=0,
        stop_reason=None,
    )


def _assert_same_state(a: TrainState, b: TrainState) -> None:
    wa, wb = pack_weights(a.regressors), pack_weights(b.regressors)
    assert wa.keys() == wb.keys()
    for k in wa:
        assert wa[k].dtype == wb[k].dtype == torch.float64
        assert torch.equal(wa[k], wb[k]), k
    assert [r.spec() for r in a.regressors] == [r.spec() for r in b.regressors]
    for f in dataclasses.fields(TrainState):
        if f.name != "regressors":
            assert getattr(a, f.name) == getattr(b, f.name), f.name


@pytest.fixture
def written(tmp_path):
    path = tmp_path / "checkpoint.safetensors"
    state = _state()
    write_checkpoint(path, state, CONFIG, DIGEST, NORM)
    return path, state


# --------------------------------------------------------------------------------- round trip


def test_round_trip_is_exact(written):
    path, state = written
    again, normalizer = read_checkpoint(path, CONFIG, DIGEST)
    _assert_same_state(state, again)
    assert normalizer == NORM
    # the rebuilt regressors predict exactly as the originals
    x = torch.linspace(-2, 2, 12, dtype=torch.float64).reshape(4, 3).numpy()
    for r0, r1 in zip(state.regressors, again.regressors, strict=True):
        assert (r0.predict(x) == r1.predict(x)).all()


def test_file_holds_the_documented_state_and_tensors(written):
    path, state = written
    with safe_open(str(path), framework="pt") as handle:
        body = json.loads(handle.metadata()["state"])
        names = sorted(handle.keys())
    assert names == sorted(pack_weights(state.regressors))
    assert body == {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "config": CONFIG,
        "digest": DIGEST,
        "normalizer": NORM.to_dict(),
        "iteration": 2,
        "etas": state.etas,
        "regressors": [r.spec() for r in state.regressors],
        "history": state.history,
        "best_iteration": 2,
        "best_score": 0.7000000000000001,
        "stale": 0,
        "stop_reason": None,
        "negatives": [],
        "driven": [],
    }


def test_fresh_state_with_infinite_best_score_round_trips(tmp_path):
    path = tmp_path / "c.safetensors"
    fresh = TrainState()
    assert fresh.best_score == -math.inf
    write_checkpoint(path, fresh, CONFIG, DIGEST, NORM)
    with safe_open(str(path), framework="pt") as handle:
        assert json.loads(handle.metadata()["state"])["best_score"] is None  # JSON has no -inf
    again, _ = read_checkpoint(path, CONFIG, DIGEST)
    _assert_same_state(fresh, again)


def test_a_finished_state_round_trips(tmp_path):
    path = tmp_path / "c.safetensors"
    done = dataclasses.replace(_state(), stale=3, stop_reason="early_stopping", best_iteration=1)
    write_checkpoint(path, done, CONFIG, DIGEST, NORM)
    again, _ = read_checkpoint(path, CONFIG, DIGEST)
    _assert_same_state(done, again)


# ------------------------------------------------------------------------ refusing other runs


@pytest.mark.parametrize("key", FREE_SETTINGS)
def test_free_settings_may_change(written, key):
    path, state = written
    again, _ = read_checkpoint(path, {**CONFIG, key: 1000}, DIGEST)
    _assert_same_state(state, again)


def test_other_settings_are_refused_and_named(written):
    path, _ = written
    with pytest.raises(InputError, match=r"other settings: margin$") as exc:
        read_checkpoint(path, {**CONFIG, "margin": CONFIG["margin"] + 0.5}, DIGEST)
    assert str(path) in str(exc.value) and not isinstance(exc.value, FormatError)
    other = {**CONFIG, "seed": 5, "rule": "paper", "iterations": 1}
    with pytest.raises(InputError, match=r"other settings: rule, seed$"):
        read_checkpoint(path, other, DIGEST)
    nested = {**CONFIG, "mlp": {**CONFIG["mlp"], "hidden": [4]}}
    with pytest.raises(InputError, match=r"other settings: mlp$"):
        read_checkpoint(path, nested, DIGEST)
    with pytest.raises(InputError, match="other settings: brand_new"):
        read_checkpoint(path, {**CONFIG, "brand_new": 1}, DIGEST)


def test_other_data_is_refused(written):
    path, _ = written
    with pytest.raises(InputError, match="other worlds or demonstrations") as exc:
        read_checkpoint(path, CONFIG, "cd" * 32)
    assert str(path) in str(exc.value) and not isinstance(exc.value, FormatError)


# ------------------------------------------------------------------------------ corrupt files


def _raw_checkpoint(path, body, tensors=None):
    path.write_bytes(save_tensors(tensors or {}, metadata={"state": json.dumps(body)}))


def _body(path):
    with safe_open(str(path), framework="pt") as handle:
        tensors = {k: handle.get_tensor(k) for k in handle.keys()}  # noqa: SIM118
        return json.loads(handle.metadata()["state"]), tensors


def test_truncated_missing_or_foreign_files_are_format_errors(written, tmp_path):
    path, _ = written
    blob = path.read_bytes()
    path.write_bytes(blob[: len(blob) // 2])
    with pytest.raises(FormatError, match="corrupt or unreadable checkpoint") as exc:
        read_checkpoint(path, CONFIG, DIGEST)
    assert str(path) in str(exc.value)
    with pytest.raises(FormatError, match="corrupt or unreadable checkpoint"):
        read_checkpoint(tmp_path / "missing.safetensors", CONFIG, DIGEST)
    plain = tmp_path / "plain.safetensors"
    plain.write_bytes(save_tensors({"x": torch.zeros(2)}))  # no "state" metadata
    with pytest.raises(FormatError, match="corrupt or unreadable checkpoint"):
        read_checkpoint(plain, CONFIG, DIGEST)
    plain.write_bytes(save_tensors({"x": torch.zeros(2)}, metadata={"state": "{oops"}))
    with pytest.raises(FormatError, match="corrupt or unreadable checkpoint"):
        read_checkpoint(plain, CONFIG, DIGEST)


@pytest.mark.parametrize(
    "change",
    [{"format": "roughnav.costmodel"}, {"version": 2}, {"version": None}],
    ids=["format", "version", "no-version"],
)
def test_other_format_or_version_is_refused(written, change):
    path, _ = written
    body, tensors = _body(path)
    _raw_checkpoint(path, {**body, **change}, tensors)
    with pytest.raises(FormatError, match="not a roughnav checkpoint of version 1") as exc:
        read_checkpoint(path, CONFIG, DIGEST)
    assert str(path) in str(exc.value)


@pytest.mark.parametrize("key", ["iteration", "etas", "regressors", "history", "best_iteration",
                                 "best_score", "stale", "stop_reason", "normalizer"])  # fmt: skip
def test_missing_state_fields_are_format_errors(written, key):
    path, _ = written
    body, tensors = _body(path)
    del body[key]
    _raw_checkpoint(path, body, tensors)
    with pytest.raises(FormatError, match="corrupt checkpoint state") as exc:
        read_checkpoint(path, CONFIG, DIGEST)
    assert key in str(exc.value) and str(path) in str(exc.value)


def test_tensors_that_do_not_fit_the_specs_are_format_errors(written):
    path, _ = written
    body, tensors = _body(path)
    tensors["t001.weight"] = torch.zeros(7, dtype=torch.float64)
    _raw_checkpoint(path, body, tensors)
    with pytest.raises(FormatError, match="regressor 1") as exc:
        read_checkpoint(path, CONFIG, DIGEST)
    assert str(path) in str(exc.value)
    body, tensors = _body(path)
    tensors["t001.weight"] = torch.zeros(3, dtype=torch.float64)
    tensors["t002.bias"] = torch.zeros(1, dtype=torch.float64)
    _raw_checkpoint(path, body, tensors)
    with pytest.raises(FormatError, match="more regressors than its config lists"):
        read_checkpoint(path, CONFIG, DIGEST)


@pytest.mark.parametrize("config", ["abc", [1, 2]], ids=["string", "list"])
def test_non_object_config_is_a_format_error(written, config):
    path, _ = written
    body, tensors = _body(path)
    _raw_checkpoint(path, {**body, "config": config}, tensors)
    with pytest.raises(FormatError):
        read_checkpoint(path, CONFIG, DIGEST)


# ------------------------------------------------------------------------------ atomic writes


class _DiskFull(OSError):
    pass


class _Killed(BaseException):
    """Stands for a signal or KeyboardInterrupt arriving mid-write."""


def _fail_midway(error, seen):
    """An atomic_write whose handle writes half the bytes and then raises ``error``."""
    real = checkpoint_module.atomic_write

    @contextlib.contextmanager
    def broken(path, mode="wb"):
        with real(path, mode) as handle:

            class Half:
                def write(self, data):
                    handle.write(data[: len(data) // 2])
                    handle.flush()
                    seen.append(sorted(p.name for p in path.parent.iterdir()))
                    seen.append(path.read_bytes() if path.exists() else None)
                    raise error

            yield Half()

    return broken


@pytest.mark.parametrize("error", [_DiskFull(28, "No space left on device"), _Killed()],
                         ids=["oserror", "interrupt"])  # fmt: skip
def test_a_write_failing_midway_leaves_the_previous_checkpoint(written, monkeypatch, error):
    path, state = written
    before = path.read_bytes()
    seen: list = []
    monkeypatch.setattr(checkpoint_module, "atomic_write", _fail_midway(error, seen))
    later = dataclasses.replace(state, iteration=3, etas=[*state.etas, 0.5], stale=1)
    later.regressors = [*state.regressors, LinearRegressor(3, output="logistic")]
    with pytest.raises(type(error)):
        write_checkpoint(path, later, CONFIG, DIGEST, NORM)
    # midway: the bytes went to a temporary file beside the target, which was untouched
    names, target = seen
    assert target == before
    assert len(names) == 2 and path.name in names
    (tmp,) = [n for n in names if n != path.name]
    assert tmp.startswith(f".{path.name}.") and tmp.endswith(".tmp")
    # after: the old checkpoint is intact, readable, and no temporary file is left
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]
    again, _ = read_checkpoint(path, CONFIG, DIGEST)
    _assert_same_state(state, again)


@pytest.mark.parametrize("step", ["fsync", "replace"])
def test_a_failure_before_the_rename_leaves_the_previous_checkpoint(written, monkeypatch, step):
    path, state = written
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise _DiskFull(5, "Input/output error")

    monkeypatch.setattr(os, step, boom)
    with pytest.raises(_DiskFull):
        write_checkpoint(path, dataclasses.replace(state, iteration=3), CONFIG, DIGEST, NORM)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]


def test_a_failed_first_write_leaves_no_file(tmp_path, monkeypatch):
    path = tmp_path / "c.safetensors"
    monkeypatch.setattr(checkpoint_module, "atomic_write", _fail_midway(_DiskFull(28, "x"), []))
    with pytest.raises(_DiskFull):
        write_checkpoint(path, _state(), CONFIG, DIGEST, NORM)
    assert list(tmp_path.iterdir()) == []


def test_a_later_write_replaces_the_checkpoint_whole(written):
    path, state = written
    later = dataclasses.replace(state, iteration=3, etas=[*state.etas, 0.5], stale=1)
    later.regressors = [*state.regressors, LinearRegressor(3, output="logistic")]
    write_checkpoint(path, later, CONFIG, DIGEST, NORM)
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]
    again, _ = read_checkpoint(path, CONFIG, DIGEST)
    _assert_same_state(later, again)


def test_missing_output_folder_is_an_input_error(tmp_path):
    path = tmp_path / "nowhere" / "c.safetensors"
    with pytest.raises(InputError, match="does not exist"):
        write_checkpoint(path, _state(), CONFIG, DIGEST, NORM)


def test_a_checkpoint_from_before_the_method_setting_resumes_as_learch(written, tmp_path):
    path, _ = written
    body, tensors = _body(path)
    for key in ("method", "maxent"):
        del body["config"][key]
    old = tmp_path / "old.safetensors"
    _raw_checkpoint(old, body, tensors)
    read_checkpoint(old, CONFIG, body["digest"])  # no error: it ran LEARCH
    other = {**CONFIG, "maxent": {**CONFIG["maxent"], "steps": 7}}
    with pytest.raises(InputError, match="maxent"):
        read_checkpoint(old, other, body["digest"])
