"""``sim.cli._outputs``: outputs against inputs and existing files, the output lock, staging."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from learch.errors import InputError
from sim.cli._outputs import check_output_file, check_run_folder, hold_output, staged_run_folder


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "w.npz").write_bytes(b"world")
    os.link(tmp_path / "w.npz", tmp_path / "hard.npz")
    (tmp_path / "M").mkdir()
    (tmp_path / "M" / "config.json").write_text("{}")
    (tmp_path / "sub").mkdir()
    return tmp_path


def _dead_pid() -> int:
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], check=True,
                          capture_output=True, text=True)  # fmt: skip
    return int(done.stdout)


@pytest.mark.parametrize(
    ("out", "inputs", "words"),
    [
        ("w.npz", ["w.npz"], ["w.npz", "is the input"]),
        ("sub/../w.npz", ["w.npz"], ["is the input"]),
        ("w.npz", ["hard.npz"], ["hard.npz", "is the input"]),
        ("M/config.json", ["M"], ["inside the input folder M"]),
        ("w.npz", [], ["exists", "--force"]),
        ("sub", [], ["is a folder"]),
        ("nowhere/x.npz", [], ["does not exist"]),
    ],
)
def test_output_file_refusals(folder, out, inputs, words):
    with pytest.raises(InputError) as info:
        check_output_file(out, inputs, force="exists" not in words)
    for word in words:
        assert word in str(info.value)


def test_output_file_accepted(folder):
    assert check_output_file("new.npz", ["w.npz", "M"], force=False).name == "new.npz"
    check_output_file("w.npz", ["M"], force=True)  # an existing non-input, with --force


@pytest.mark.parametrize(
    ("cwd", "out", "inputs", "words"),
    [
        (".", "M", ["M/config.json"], ["holds the input M/config.json"]),
        (".", "M", ["M"], ["is the input"]),
        (".", "M/run", ["M"], ["inside the input folder"]),
        ("sub", ".", [], ["current folder"]),
        ("sub", "..", [], ["current folder"]),
        (".", "w.npz", [], ["not a folder"]),
        (".", "M", [], ["not empty", "--force"]),
    ],
)
def test_run_folder_refusals(folder, monkeypatch, cwd, out, inputs, words):
    monkeypatch.chdir(folder / cwd)
    with pytest.raises(InputError) as info:
        check_run_folder(out, inputs, force="--force" not in words)
    for word in words:
        assert word in str(info.value)


def test_a_folder_written_in_place_may_be_the_current_one(folder, monkeypatch):
    monkeypatch.chdir(folder / "M")
    assert str(check_run_folder(".", [], force=True, staged=False)) == "."
    with pytest.raises(InputError, match="current folder"):
        check_run_folder(".", [], force=True)


def test_a_held_output_is_refused_and_the_lock_file_goes(folder):
    with hold_output("M", "model folder"):
        lock = folder / ".M.lock"
        assert lock.read_text().strip() == str(os.getpid())
        busy = rf"M: the output folder is in use by another roughnav run \(pid {os.getpid()}\)"
        with pytest.raises(InputError, match=busy), hold_output(folder / "sub" / ".." / "M"):
            pass
    assert not lock.exists()
    lock.write_text("12345\n")  # left by a killed run: it locks nothing
    with hold_output("M"):
        pass
    assert not lock.exists()


def test_staging_leaves_nothing_on_failure_and_removes_the_parents_it_made(folder):
    before = sorted(p.name for p in folder.iterdir())
    with pytest.raises(RuntimeError), staged_run_folder("new/deeper/run", parents=True) as stage:
        (stage / "x").write_text("partial")
        raise RuntimeError
    assert sorted(p.name for p in folder.iterdir()) == before
    with staged_run_folder("new/deeper/run", parents=True) as stage:
        (stage / "x").write_text("done")
    assert (folder / "new" / "deeper" / "run" / "x").read_text() == "done"
    assert sorted(p.name for p in (folder / "new" / "deeper").iterdir()) == ["run"]


def test_staging_replaces_only_with_force_and_only_when_complete(folder):
    with staged_run_folder("run") as stage:
        (stage / "a").write_text("first")
    with pytest.raises(InputError, match="not empty"), staged_run_folder("run"):
        pass
    with pytest.raises(RuntimeError), staged_run_folder("run", force=True) as stage:
        raise RuntimeError
    assert (folder / "run" / "a").read_text() == "first"
    with staged_run_folder("run", force=True) as stage:
        (stage / "b").write_text("second")
    assert sorted(p.name for p in (folder / "run").iterdir()) == ["b"]
    assert not [p.name for p in folder.iterdir() if p.name.startswith(".")]


def test_staging_cleans_up_after_dead_runs_only(folder):
    dead, alive = _dead_pid(), os.getpid()
    stale = folder / f".run.{dead}.abc123.partial"
    live = folder / f".run.{alive}.abc123.partial"
    other = folder / f".other.{dead}.abc123.partial"
    for path in (stale, live, other):
        path.mkdir()
    old = folder / f".run.{dead}.xyz.old"
    (old / "run").mkdir(parents=True)
    (old / "run" / "metrics.json").write_text("the previous run")
    with staged_run_folder("elsewhere"):
        pass
    assert stale.exists() and old.exists()  # another output's leftovers are not touched
    with pytest.raises(RuntimeError), staged_run_folder("run"):
        raise RuntimeError
    assert not stale.exists() and live.exists() and other.exists() and not old.exists()
    # the previous run, moved aside by a run that died before moving its own in, is put back
    assert (folder / "run" / "metrics.json").read_text() == "the previous run"
