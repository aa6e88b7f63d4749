"""Issue 21, faults: killed runs, failed renames and refused runs leave nothing behind.

The ``slow_demo_*`` tests run a real, reduced ``roughnav demo --quick`` (about 8 s to its drive
stage) in a session of its own, signal it while its rollout workers drive, and look for
survivors in ``/proc``: every process of its process group and every descendant seen before the
signal must be gone within :data:`GRACE_S`. Any survivor is killed by its pid afterwards.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hostile_helpers import ENV, assert_refused, assert_unchanged, snapshot

GRACE_S = 5.0
"""How long the processes of a signalled run may take to exit."""

FAULT_DEMO = [
    "demo", "--quick", "--size-m", "48", "--train-worlds", "1", "--test-worlds", "1",
    "--train-demos", "3", "--test-demos", "4", "--iterations", "1", "--features", "hybrid",
    "--rollouts", "4", "--record-rollouts", "0", "--workers", "2",
]  # fmt: skip


# -- /proc -------------------------------------------------------------------------------------


def _stat(pid: int) -> tuple[str, int, int] | None:
    """``(state, ppid, pgrp)`` of a process, or None if it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    fields = text[text.rindex(")") + 2 :].split()
    return fields[0], int(fields[1]), int(fields[2])


def _alive(pid: int) -> bool:
    stat = _stat(pid)
    return stat is not None and stat[0] not in ("Z", "X")


def _children(pid: int) -> set[int]:
    found: set[int] = set()
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
    except FileNotFoundError:
        return found
    for task in tasks:
        with contextlib.suppress(FileNotFoundError, ProcessLookupError):
            found |= {int(c) for c in Path(f"/proc/{pid}/task/{task}/children").read_text().split()}
    return found


def _descendants(pid: int) -> set[int]:
    found, todo = set(), [pid]
    while todo:
        for child in _children(todo.pop()) - found:
            found.add(child)
            todo.append(child)
    return found


def _group(pgid: int) -> set[int]:
    members = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            stat = _stat(int(entry))
            if stat is not None and stat[2] == pgid and stat[0] not in ("Z", "X"):
                members.add(int(entry))
    return members


def _survivors(pids: set[int], pgid: int) -> set[int]:
    deadline = time.monotonic() + GRACE_S
    while True:
        left = {p for p in pids if _alive(p)} | _group(pgid)
        if not left or time.monotonic() > deadline:
            return left
        time.sleep(0.05)


def _describe(pids: set[int]) -> list[str]:
    out = []
    for pid in sorted(pids):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()[:120]
        except OSError:
            cmd = "?"
        out.append(f"{pid} {_stat(pid)} {cmd}")
    return out


def _kill_all(pids: set[int]) -> None:
    for pid in pids:
        if _alive(pid):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)


# -- demo runs ---------------------------------------------------------------------------------


def _start_demo(root: Path, logs: Path, name: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "sim.cli", *FAULT_DEMO, "--out", str(root / "run")],
        cwd=root,
        env={**ENV, "PYTHONFAULTHANDLER": "1"},  # SIGABRT then prints every thread's stack
        stdin=subprocess.DEVNULL,
        stdout=open(logs / f"{name}.out", "wb"),
        stderr=open(logs / f"{name}.err", "wb"),
        start_new_session=True,
    )


def _wait_for_workers(proc: subprocess.Popen, timeout: float = 120.0) -> set[int]:
    """Wait until the run has child processes (its rollout pool: the drive stage)."""
    deadline = time.monotonic() + timeout
    while True:
        assert proc.poll() is None, "the demo ended before its drive stage"
        kids = _descendants(proc.pid)
        if kids:
            time.sleep(0.5)  # let the workers take their first rollouts
            return kids | _descendants(proc.pid)
        assert time.monotonic() < deadline, "the demo never reached its drive stage"
        time.sleep(0.02)


def _partials(root: Path) -> set[str]:
    return {p.name for p in root.iterdir() if p.name.endswith(".partial")}


def _err(logs: Path, name: str) -> str:
    return (logs / f"{name}.err").read_bytes().decode(errors="replace")[-3000:]


def _stacks(proc: subprocess.Popen, logs: Path) -> str:
    """Where a hung run's threads are: SIGABRT makes its fault handler print them on stderr."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(proc.pid, signal.SIGABRT)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10)
    return (logs / "a.err").read_bytes().decode(errors="replace")[-8000:]


@pytest.fixture
def demo_root(tmp_path):
    root, logs = tmp_path / "parent", tmp_path / "logs"
    root.mkdir()
    logs.mkdir()
    return root, logs


def test_slow_demo_terminated_during_its_drive_leaves_no_process_and_no_partial(demo_root):
    """SIGTERM is handled as SIGINT is (SIGINT itself is the next test's way to stop a run)."""
    root, logs = demo_root
    signum = signal.SIGTERM
    demo = _start_demo(root, logs, "a")
    seen: set[int] = set()
    try:
        seen = _wait_for_workers(demo)
        os.kill(demo.pid, signum)
        try:
            code = demo.wait(timeout=60)
        except subprocess.TimeoutExpired:
            stacks = _stacks(demo, logs)
            pytest.fail(f"the demo did not end within 60 s of {signum.name}:\n{stacks}")
        survivors = _survivors(seen | {demo.pid}, demo.pid)
        assert code > 0, f"{signum.name} was not handled: exit {code}\n{_err(logs, 'a')}"
        assert "Traceback" not in _err(logs, "a"), _err(logs, "a")
        assert not survivors, f"alive after {signum.name}: {_describe(survivors)}"
        assert sorted(p.name for p in root.iterdir()) == [], "left in the parent folder"
    finally:
        _kill_all(seen | {demo.pid} | _group(demo.pid))
        if demo.poll() is None:
            demo.kill()
            demo.wait()


def test_slow_demo_killed_during_its_drive_leaves_no_worker_and_the_next_run_cleans_up(
    demo_root,
):
    root, logs = demo_root
    first = _start_demo(root, logs, "a")
    second = None
    seen: set[int] = set()
    try:
        seen = _wait_for_workers(first)
        os.kill(first.pid, signal.SIGKILL)
        first.wait(timeout=30)
        survivors = _survivors(seen, first.pid)
        assert not survivors, f"rollout workers outlived their parent: {_describe(survivors)}"
        stale = _partials(root)

        second = _start_demo(root, logs, "b")
        deadline = time.monotonic() + 120
        while not (_partials(root) - stale) and second.poll() is None:
            assert time.monotonic() < deadline, "the next run never started its run folder"
            time.sleep(0.02)
        deadline = time.monotonic() + 2.0
        while (_partials(root) & stale) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not (_partials(root) & stale), (
            f"the next run left the dead run's partial output: {sorted(_partials(root) & stale)}"
        )
        if second.poll() is None:
            os.kill(second.pid, signal.SIGINT)
        code = second.wait(timeout=60)
        assert code in (0, 130), _err(logs, "b")
        assert not _partials(root), f"left behind: {sorted(_partials(root))}"
    finally:
        procs = [p for p in (first, second) if p is not None]
        _kill_all(seen | {p.pid for p in procs} | set().union(*(_group(p.pid) for p in procs)))
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


# -- a failed final rename strands nothing -----------------------------------------------------


@pytest.mark.parametrize(
    ("out", "where"),
    [
        pytest.param(".", "E-run", id="out-dot-from-inside-the-run-folder"),
        pytest.param("..", "E-run/sub", id="out-dot-dot-from-a-subfolder"),
    ],
)
@pytest.mark.parametrize("command", ["evaluate", "simulate"])
def test_replacing_the_current_folder_strands_nothing(cli, case, out, where, command):
    root = case.root
    run = root / "E-run"
    (run / "sub").mkdir(parents=True)
    (run / "metrics.json").write_text('{"note": "the previous run"}\n')
    for name in ("w.npz", "one.geojson", "M"):
        source = root / name
        target = root / "inputs" / name
        target.parent.mkdir(exist_ok=True)
        (shutil.copytree if source.is_dir() else shutil.copy2)(source, target)
    up = "../" * where.count("/") + "../inputs"
    if command == "evaluate":
        argv = ["evaluate", "--model", f"{up}/M", "--world", f"{up}/w.npz", "--demos",
                f"{up}/one.geojson", "--n-boot", "10"]  # fmt: skip
    else:
        argv = ["simulate", "--world", f"{up}/w.npz", "--path", f"{up}/one.geojson",
                "--workers", "1"]  # fmt: skip
    before_parent = {p.name for p in root.iterdir()}
    before_run = snapshot(run)
    result = cli(*argv, "--out", out, "--force", cwd=root / where)
    assert "Traceback" not in result.stderr, result.stderr
    stranded = sorted({p.name for p in root.iterdir()} - before_parent)
    assert not stranded, (
        f"stranded in the parent folder: {stranded}; exit {result.returncode}, "
        f"stderr: {result.stderr[-1500:]}"
    )
    if result.returncode == 0:
        assert (run / ("metrics.json" if command == "evaluate" else "simulate.json")).is_file()
    else:
        assert_unchanged(before_run, run)
        assert_refused(result, ("--out", "E-run", "folder"))


# -- refused runs leave no folder they created -------------------------------------------------


def _one_cell_track(case) -> list[str]:
    x, y = (float(v) for v in case.inputs.start.split(","))
    (case.root / "tiny.geojson").write_text(
        '{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {}, '
        f'"geometry": {{"type": "LineString", "coordinates": [[{x}, {y}], [{x + 0.5}, {y}]]}}}}]}}'
    )
    return ["--demos", "tiny.geojson"]


@pytest.mark.parametrize(
    ("inputs", "out", "names"),
    [
        pytest.param(_one_cell_track, "model", ("tiny.geojson",), id="one-cell-demonstration"),
        pytest.param(
            _one_cell_track, "new/model", ("tiny.geojson",), id="one-cell-demonstration-nested-out"
        ),
    ],
)
def test_refused_train_leaves_no_model_folder(cli, case, inputs, out, names):
    argv = [
        "train", "--world", "w.npz", *inputs(case), "--features", "hybrid", "--rule",
        "exponentiated", "--regressor", "linear", "--iterations", "1", "--out", out,
    ]  # fmt: skip
    if out.startswith("new/"):
        (case.root / "new").mkdir()
    case.snap()
    result = cli(*argv, cwd=case.root)
    case.unchanged()
    assert_refused(result, *names)


@pytest.mark.parametrize(
    ("extra", "out", "option"),
    [
        pytest.param(
            ["--seed=-1"], "new/run", ("--seed", "seed"), id="seed-minus-1-in-a-new-parent"
        ),
        pytest.param(
            ["--cell-size", "100"],
            "new/deeper/run",
            ("--cell-size", "cell_size"),
            id="bad-cell-size-two-new-parents",
        ),
        pytest.param(
            ["--kind", "moon"], "new/run", ("--kind", "kind"), id="unknown-kind-in-a-new-parent"
        ),
    ],
)
def test_refused_demo_leaves_no_parent_folder_it_created(cli, case, extra, out, option):
    case.snap()
    result = cli(*FAULT_DEMO, *extra, "--out", out, cwd=case.root)
    case.unchanged()
    assert_refused(result, option)
