"""Validators shared by every public boundary: one per concept, with the strictest behaviour.

Each raises :class:`learch.errors.InputError` naming the value, what it is, and the allowed
range. Grid concepts (cell size, cells, inside the grid) live in :mod:`learch.grid`; these are
the others.

>>> check_seed(3, "--seed")
3
>>> check_count(10, "--n", limit=1000)
10
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable

from learch.errors import InputError

__all__ = ["MAX_SEED", "check_count", "check_finite", "check_seed", "check_unique_ids"]

MAX_SEED = 2**63 - 1
"""Largest seed accepted (numpy's ``SeedSequence`` takes any non-negative integer; torch's
generators take 64-bit ones)."""


def _integer(value: object, name: str) -> int:
    if isinstance(value, bool):
        raise InputError(f"{name} must be an integer, got {value!r}")
    try:
        return operator.index(value)  # int, numpy integers; not floats or strings
    except TypeError:
        if isinstance(value, float) and value.is_integer():
            return int(value)
        raise InputError(f"{name} must be an integer, got {value!r}") from None


def check_seed(value: object, name: str = "seed") -> int:
    """A seed: an integer in ``[0, MAX_SEED]``."""
    seed = _integer(value, name)
    if not 0 <= seed <= MAX_SEED:
        raise InputError(f"{name} must be an integer in [0, 2**63 - 1], got {seed}")
    return seed


def check_count(value: object, name: str, limit: int, minimum: int = 1) -> int:
    """A count in ``[minimum, limit]``; the limit is named in the message.

    >>> check_count(10**9, "--n", limit=100_000)
    Traceback (most recent call last):
    ...
    learch.errors.InputError: --n must be an integer in [1, 100000], got 1000000000
    """
    count = _integer(value, name)
    if not minimum <= count <= limit:
        raise InputError(f"{name} must be an integer in [{minimum}, {limit}], got {count}")
    return count


def check_finite(value: object, name: str, low: float = -math.inf, high: float = math.inf) -> float:
    """A finite real number in ``[low, high]`` (booleans and strings are refused)."""
    if isinstance(value, bool | str | bytes) or not hasattr(value, "__float__"):
        raise InputError(f"{name} must be a number, got {value!r}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(number) and low <= number <= high):
        raise InputError(f"{name} must be a finite number in [{low:g}, {high:g}], got {value!r}")
    return number


def check_unique_ids(ids: Iterable[str], where: str) -> list[str]:
    """``ids`` as a list, refusing any id given twice (never silently keeping the last)."""
    seen: set[str] = set()
    out = []
    for world_id in ids:
        if world_id in seen:
            raise InputError(f"{where}: world_id {world_id!r} is given twice")
        seen.add(world_id)
        out.append(world_id)
    return out
