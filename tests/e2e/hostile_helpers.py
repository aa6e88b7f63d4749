"""Shared pieces of the hostile-input suite (issue 21): running the CLI, the contract, fixtures.

The contract every refused command must keep (``docs/cli.md``): exit status 2, exactly one
visible line on stderr that names the file or option at fault, no traceback, and no file
created, changed or removed (:func:`snapshot` hashes a whole folder, hidden entries included).

"Visible" means what a terminal shows: within a line, text overwritten by a carriage return
(a progress bar cleared with ``\\r``) does not count.

Commands run through :class:`CLI`: by default a fork server (``hostile_forkserver.py``) that
imports torch, numba and MuJoCo once; with ``HOSTILE_CLI=subprocess`` each command is a fresh
``python -m sim.cli`` process.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import resource
import select
import shlex
import signal
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
SERVER = Path(__file__).with_name("hostile_forkserver.py")
ENV = {
    **os.environ,
    "MUJOCO_GL": "egl",
    "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])),
}
ENV.pop("DISPLAY", None)
ENV.pop("WAYLAND_DISPLAY", None)
MODE = os.environ.get("HOSTILE_CLI", "fork")
GIB = 1 << 30
SUBPROCESS_BASELINE_MB = 250
"""Resident size of a fresh interpreter with the CLI's imports (the fork server measures it)."""


@dataclass
class Result:
    """What one command did."""

    argv: list[str]
    returncode: int
    stdout: str
    stderr: str
    maxrss_mb: float
    """Peak resident size of the command, MiB."""
    baseline_mb: float
    """Resident size the command started from (measured in fork mode, estimated otherwise)."""

    @property
    def grown_mb(self) -> float:
        """How much memory the command took beyond its starting point, MiB."""
        return self.maxrss_mb - self.baseline_mb


def args(text: str) -> list[str]:
    """A command line written as one string, split as a shell would."""
    return shlex.split(text)


def visible_lines(text: str) -> list[str]:
    """The non-blank lines a terminal would show: only what follows a line's last ``\\r``."""
    shown = (line.rsplit("\r", 1)[-1] for line in text.split("\n"))
    return [line for line in shown if line.strip()]


def _exit_code(status: int) -> int:
    return os.waitstatus_to_exitcode(status)


class CLI:
    """Runs ``roughnav ARGS`` (``python -m sim.cli``) in a folder and returns a :class:`Result`."""

    def __init__(self, mode: str = MODE) -> None:
        self.mode = mode
        self.logs = Path(tempfile.mkdtemp(prefix="hostile-cli-"))
        self.count = 0
        self.server: subprocess.Popen | None = None
        self._buffer = b""
        if mode == "fork":
            self._start_server()

    def _start_server(self) -> None:
        self.server = subprocess.Popen(
            [sys.executable, str(SERVER)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=open(self.logs / "server.err", "wb"),  # noqa: SIM115 - lives with the server
            env=ENV,
            cwd=self.logs,
        )
        ready = self._read(timeout=120)
        assert ready.get("ready"), ready

    def _read(self, timeout: float) -> dict:
        assert self.server is not None and self.server.stdout is not None
        fd = self.server.stdout.fileno()
        deadline = time.monotonic() + timeout
        while b"\n" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError
            readable, _, _ = select.select([fd], [], [], left)
            if readable:
                chunk = os.read(fd, 65536)
                if not chunk:
                    err = (self.logs / "server.err").read_text(errors="replace")
                    raise RuntimeError(f"fork server died: {err[-2000:]}")
                self._buffer += chunk
        line, self._buffer = self._buffer.split(b"\n", 1)
        return json.loads(line)

    def __call__(
        self,
        *args: str | os.PathLike,
        cwd: Path,
        env: dict[str, str] | None = None,
        timeout: float = 240,
        address_space: int | None = None,
    ) -> Result:
        """Run one command; ``address_space`` caps the memory it may map beyond its start."""
        argv = [str(a) for a in args]
        self.count += 1
        out = self.logs / f"{self.count:04d}.out"
        err = self.logs / f"{self.count:04d}.err"
        full_env = {**ENV, **(env or {})}
        if self.mode == "fork":
            code, maxrss, base = self._run_forked(
                argv, cwd, full_env, out, err, timeout, address_space
            )
        else:
            code, maxrss, base = self._run_subprocess(
                argv, cwd, full_env, out, err, timeout, address_space
            )
        return Result(
            argv,
            code,
            out.read_bytes().decode(errors="replace"),  # keep "\r": see visible_lines
            err.read_bytes().decode(errors="replace"),
            maxrss / 1024,
            base / 1024,
        )

    def _run_forked(self, argv, cwd, env, out, err, timeout, address_space):
        assert self.server is not None and self.server.stdin is not None
        request = {
            "argv": argv,
            "cwd": str(cwd),
            "env": env,
            "stdout": str(out),
            "stderr": str(err),
            "address_space": address_space,
        }
        self.server.stdin.write((json.dumps(request) + "\n").encode())
        self.server.stdin.flush()
        pid = self._read(timeout=30)["pid"]
        try:
            done = self._read(timeout=timeout)
        except TimeoutError:
            os.killpg(pid, signal.SIGKILL)
            done = self._read(timeout=30)
            raise AssertionError(f"roughnav {' '.join(argv)} ran past {timeout} s") from None
        base = Path(f"{err}.base")
        baseline = int(base.read_text() or 0) if base.is_file() else 0
        return _exit_code(done["status"]), done["maxrss_kb"], baseline

    def _run_subprocess(self, argv, cwd, env, out, err, timeout, address_space):
        def limit() -> None:
            if address_space:
                cap = 2 * GIB + address_space
                resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

        with open(out, "wb") as stdout, open(err, "wb") as stderr:
            proc = subprocess.Popen(
                [sys.executable, "-m", "sim.cli", *argv],
                cwd=cwd,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=stdout,
                stderr=stderr,
                start_new_session=True,
                preexec_fn=limit,
            )
        deadline = time.monotonic() + timeout
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() > deadline:
                os.killpg(proc.pid, signal.SIGKILL)
                os.wait4(proc.pid, 0)
                proc.returncode = -9
                raise AssertionError(f"roughnav {' '.join(argv)} ran past {timeout} s")
            time.sleep(0.02)
        proc.returncode = _exit_code(status)
        return proc.returncode, usage.ru_maxrss, SUBPROCESS_BASELINE_MB * 1024

    def close(self) -> None:
        """Stop the fork server and remove the commands' output files."""
        import shutil

        if self.server is not None:
            assert self.server.stdin is not None
            self.server.stdin.close()
            try:
                self.server.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.server.kill()
                self.server.wait()
            self.server = None
        shutil.rmtree(self.logs, ignore_errors=True)


def _matches(line: str, expected: str | tuple[str, ...]) -> bool:
    options = (expected,) if isinstance(expected, str) else expected
    return any(option.lower() in line.lower() for option in options)


def assert_refused(result: Result, *names: str | tuple[str, ...]) -> str:
    """Exit 2, one visible stderr line naming each of ``names`` (a tuple: any of), no traceback.

    Returns the line.
    """
    shown = f"roughnav {' '.join(result.argv)}\n--- exit {result.returncode}, stderr:\n"
    shown += result.stderr[-4000:]
    assert "Traceback" not in result.stderr, shown
    assert result.returncode == 2, shown
    lines = visible_lines(result.stderr)
    assert len(lines) == 1, shown
    for name in names:
        assert _matches(lines[0], name), f"the message does not name {name!r}: {lines[0]!r}"
    return lines[0]


def assert_succeeded(result: Result) -> None:
    """Exit 0 and no traceback."""
    shown = f"roughnav {' '.join(result.argv)}\n--- exit {result.returncode}, stderr:\n"
    assert result.returncode == 0 and "Traceback" not in result.stderr, (
        shown + result.stderr[-4000:]
    )


def numbers_in(text: str) -> list[float]:
    """Every number written in ``text`` (``1e9``, ``4096``, ``16,777,216``, ``2.5``)."""
    found = re.findall(r"\d[\d,_]*(?:\.\d+)?(?:[eE][+-]?\d+)?", text)
    return [float(n.replace(",", "").replace("_", "")) for n in found]


def assert_names_a_limit(line: str, *given: float) -> None:
    """The message states a limit: some number other than the values the user gave."""
    assert [n for n in numbers_in(line) if n not in given], f"no limit in the message: {line!r}"


# -- snapshots ---------------------------------------------------------------------------------


def snapshot(root: Path) -> dict[str, str]:
    """Every entry under ``root`` (hidden ones too): a file's SHA-256, a link's target, dirs."""
    entries: dict[str, str] = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = Path(folder) / name
            rel = str(path.relative_to(root))
            if path.is_symlink():
                entries[rel] = f"link -> {os.readlink(path)}"
            elif path.is_dir():
                entries[rel] = "dir"
            else:
                entries[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    return entries


def assert_unchanged(before: dict[str, str], root: Path) -> None:
    """Nothing under ``root`` was created, changed or removed since ``before``."""
    after = snapshot(root)
    added = sorted(set(after) - set(before))
    removed = sorted(set(before) - set(after))
    changed = sorted(k for k in set(before) & set(after) if before[k] != after[k])
    assert not (added or removed or changed), (
        f"left behind: {added}; removed: {removed}; changed: {changed}"
    )


# -- hostile files -----------------------------------------------------------------------------


def _chunk(kind: bytes, data: bytes) -> bytes:
    return (
        struct.pack(">I", len(data))
        + kind
        + data
        + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    )


def write_png(path: Path, width: int, height: int, bit_depth: int = 8, value: int = 0) -> Path:
    """A greyscale PNG, written by hand so that any declared size (0 x 0, 20000 x 20000) works.

    The pixel rows are streamed through zlib, so a huge uniform image costs little memory and
    compresses to a small file.
    """
    header = struct.pack(">IIBBBBB", width, height, bit_depth, 0, 0, 0, 0)
    row = b"\x00" + (value.to_bytes(bit_depth // 8, "big") * width)
    packer = zlib.compressobj(9)
    parts = [packer.compress(row) for _ in range(height)]
    parts.append(packer.flush())
    data = b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header)
    data += _chunk(b"IDAT", b"".join(parts)) + _chunk(b"IEND", b"")
    path.write_bytes(data)
    return path


def write_jpeg(path: Path, size: int = 64) -> Path:
    """A real JPEG (lossy) of a smooth greyscale ramp, under whatever name ``path`` has."""
    import cv2

    ramp = np.add.outer(np.arange(size), np.arange(size)).astype(np.uint8)
    ok, blob = cv2.imencode(".jpg", ramp)
    assert ok
    path.write_bytes(blob.tobytes())
    return path


NO_META = object()
"""For :func:`write_npz`: write no ``__meta__`` entry at all."""


def write_npz(path: Path, arrays: dict[str, np.ndarray], meta: object = NO_META) -> Path:
    """An ``.npz`` with any ``__meta__``: a JSON value (``None`` is JSON null), raw ``bytes``,
    or none at all (:data:`NO_META`)."""
    payload = dict(arrays)
    if meta is not NO_META:
        raw = meta if isinstance(meta, bytes) else json.dumps(meta).encode()
        payload["__meta__"] = np.frombuffer(raw, dtype=np.uint8)
    with open(path, "wb") as handle:
        np.savez_compressed(handle, **payload)
    return path


def read_npz(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and the JSON metadata of a roughnav ``.npz``."""
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(arrays.pop("__meta__").tobytes().decode())
    return arrays, meta


def deep_json(depth: int = 100_000) -> str:
    """A JSON text nested ``depth`` lists deep: valid, and deeper than any recursive parser."""
    return "[" * depth + "]" * depth
