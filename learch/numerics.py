"""Numeric kernels pinned, so that the same seed gives the same numbers on any x86-64 machine.

numpy, torch and their BLAS libraries pick their vector kernels at run time from the CPU's
instruction set. Kernels of different widths round differently in the last bits (``exp``,
``tanh``, dot products), and LEARCH amplifies last-bit differences into other plans, other
iterations kept and other metrics. :func:`pin_numeric_kernels` asks every library for the
kernels that all x86-64 machines with AVX2 share, before numpy or torch is loaded:

- numpy's AVX-512 dispatch targets off (``NPY_DISABLE_CPU_FEATURES``);
- torch's ATen kernels at their AVX2 level (``ATEN_CPU_CAPABILITY=avx2``);
- MKL (torch's BLAS and LAPACK) in its conditional-reproducibility AVX2 branch
  (``MKL_CBWR=AVX2``);
- OpenBLAS (numpy's BLAS and LAPACK) on its Haswell kernels (``OPENBLAS_CORETYPE=Haswell``).

Each variable is only set where the environment does not set it already, so a user can choose
otherwise. Nothing is pinned on other processors. Thread counts need no pin: training runs torch
on one thread and every parallel part of the pipeline splits work into independent items, so
results do not depend on ``OMP_NUM_THREADS`` or on the number of workers.

>>> env = {}
>>> pinned = pin_numeric_kernels(env, machine="x86_64")
>>> env["ATEN_CPU_CAPABILITY"], sorted(pinned) == sorted(env)
('avx2', True)
>>> pin_numeric_kernels({}, machine="aarch64")
{}
"""

from __future__ import annotations

import os
import platform
import sys
from collections.abc import MutableMapping
from importlib.metadata import PackageNotFoundError, version

__all__ = ["PINNED_KERNELS", "numeric_environment", "pin_at_startup", "pin_numeric_kernels"]

PINNED_KERNELS = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "ATEN_CPU_CAPABILITY": "avx2",
    "MKL_CBWR": "AVX2",
    "OPENBLAS_CORETYPE": "Haswell",
}
"""Environment variables that pin the kernels on x86-64, and their values."""

_LIBRARIES = ("numpy", "torch", "scipy", "numba", "mujoco", "trimesh", "opencv-python-headless")


def pin_numeric_kernels(
    environ: MutableMapping[str, str] | None = None, machine: str | None = None
) -> dict[str, str]:
    """Set the variables of :data:`PINNED_KERNELS` that ``environ`` lacks; returns those set.

    Parameters
    ----------
    environ : mutable mapping, optional
        The environment to change (default: ``os.environ``). It only acts on libraries loaded
        after the call.
    machine : str, optional
        The processor architecture (default: ``platform.machine()``); nothing is set unless it
        is x86-64.
    """
    environ = os.environ if environ is None else environ
    machine = platform.machine() if machine is None else machine
    if machine.lower() not in ("x86_64", "amd64"):
        return {}
    added = {k: v for k, v in PINNED_KERNELS.items() if k not in environ}
    environ.update(added)
    return added


def numeric_environment() -> dict[str, object]:
    """What the numbers of a run depend on besides its configuration (JSON-able).

    The versions of the numeric libraries, the processor architecture, the kernel variables in
    effect, and whether they took effect: they do not when numpy was loaded before they were set
    (as in an interactive session that imported numpy first).
    """
    versions = {}
    for name in _LIBRARIES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    return {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "versions": versions,
        "kernels": {k: os.environ.get(k) for k in PINNED_KERNELS},
        "kernels_pinned_before_numpy": os.environ.get("_ROUGHNAV_PINNED_BEFORE_NUMPY") == "1",
    }


def pin_at_startup() -> None:
    """Pin the kernels at the start of a process (the CLI and the tools call this first)."""
    pin_numeric_kernels()
    if "numpy" not in sys.modules and "torch" not in sys.modules:
        os.environ.setdefault("_ROUGHNAV_PINNED_BEFORE_NUMPY", "1")
