"""A fork server for the hostile-input suite: ``python -m sim.cli`` without paying its imports.

A fresh ``python -m sim.cli`` spends about 3 s importing torch, numba and MuJoCo before it looks
at its arguments; the hostile suite runs about a hundred such commands. This server imports those
libraries once, then forks one child per request. The child becomes what ``python -m sim.cli
ARGS`` would be: its own working folder, environment, stdin ``/dev/null``, stdout and stderr on
files (at the file-descriptor level, so C libraries' messages are captured too), and the module
run by :func:`runpy.run_module` as ``__main__``. An exception that escapes is printed by
``sys.excepthook`` and gives exit status 1, as the interpreter does.

Protocol (one request at a time): the server prints ``{"ready": true, ...}`` on its protocol
pipe (its original stdout), then reads one JSON request per line on stdin::

    {"argv": [...], "cwd": "...", "env": {...}, "stdout": "file", "stderr": "file",
     "address_space": bytes or null}

and answers ``{"pid": PID}`` when the child starts, then ``{"status": WAIT_STATUS,
"maxrss_kb": N}`` when it ends. The child writes its resident size (kB) at its start into
``STDERR.base``, so that what the command itself allocated can be told from what it inherited.

Run the suite with ``HOSTILE_CLI=subprocess`` to use plain subprocesses instead.
"""

from __future__ import annotations

import atexit
import importlib
import importlib.util
import json
import os
import resource
import runpy
import sys
import traceback

from sim.cli.main import COMMAND_MODULES

PRELOAD = (
    "numpy",
    "scipy.ndimage",
    "torch",
    "numba",
    "safetensors.torch",
    "cv2",
    "mujoco",
    "learch",
    "learch.learning.costmodel",
    "learch.demonstrations.tracks",
    "learch.world.dem",
    "learch.learning.train",
    "learch.evaluation.evaluate",
    "sim.cli",
    *COMMAND_MODULES,
    "sim.pipeline",
    "sim.rollout",
    "sim.scene",
)
"""Imported before the first fork (best effort: a module that moved is simply not preloaded)."""


def _rss_kb() -> int:
    with open("/proc/self/status") as handle:
        for line in handle:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def _vm_size() -> int:
    with open("/proc/self/status") as handle:
        for line in handle:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0


def _child(request: dict, proto: int) -> None:
    os.close(proto)
    os.setpgid(0, 0)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.close(null)
    sys.stdin = open(os.devnull)  # noqa: SIM115 - the command's stdin, for its lifetime
    for fd, name in ((1, "stdout"), (2, "stderr")):
        target = os.open(request[name], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.dup2(target, fd)
        os.close(target)
    if request.get("address_space"):
        limit = _vm_size() + int(request["address_space"])
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    with open(request["stderr"] + ".base", "w") as handle:
        handle.write(str(_rss_kb()))
    module = request.get("module", "sim.cli")
    spec = importlib.util.find_spec(module)
    sys.modules.pop(module, None)  # ``python -m`` runs the module afresh, as ``__main__``
    sys.argv = [spec.origin if spec else module, *request["argv"]]
    code = 0
    try:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        if exc.code is None:
            code = 0
        elif isinstance(exc.code, int):
            code = exc.code
        else:
            print(exc.code, file=sys.stderr)
            code = 1
    except BaseException:
        sys.excepthook(*sys.exc_info())
        code = 1
    try:
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
    except BaseException:
        traceback.print_exc()
    finally:
        os._exit(code & 0xFF)


def serve() -> None:
    proto = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)  # stray prints of the preloaded modules must not reach the protocol pipe
    loaded = []
    try:  # as ``roughnav world show`` does before it imports pyplot
        import matplotlib

        matplotlib.use("Agg")
        later = ("matplotlib.pyplot",)
    except ImportError:
        later = ()
    for name in (*PRELOAD, *later):
        try:
            importlib.import_module(name)
            loaded.append(name)
        except Exception:
            pass

    def send(obj: dict) -> None:
        os.write(proto, (json.dumps(obj) + "\n").encode())

    send({"ready": True, "preloaded": loaded})
    for line in sys.stdin:
        if not line.strip():
            continue
        request = json.loads(line)
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            _child(request, proto)
        send({"pid": pid})
        _, status, usage = os.wait4(pid, 0)
        send({"status": status, "maxrss_kb": usage.ru_maxrss})


if __name__ == "__main__":
    serve()
