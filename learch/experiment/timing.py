"""How long each stage of a run took: wall and CPU seconds, the CPU of worker processes apart."""

from __future__ import annotations

import os
import time

CLOCKS = ("wall_s", "cpu_s", "children_cpu_s")
"""The times of one stage, seconds: wall clock (:func:`time.perf_counter`), this process's CPU
over all its threads (:func:`time.process_time`), and the CPU of its exited child processes
(``os.times()``'s ``children_user + children_system``, i.e. ``RUSAGE_CHILDREN``). Each stage
also has its ``start_s``, wall seconds from the clock's start to the stage's, which orders the
stages where a JSON writer sorts the keys."""


def _now() -> tuple[float, float, float]:
    t = os.times()
    return time.perf_counter(), time.process_time(), t.children_user + t.children_system


class StageClock:
    """Times consecutive stages: each :meth:`lap` closes the stage begun by the one before.

    A child process's CPU counts only once the child has exited and been waited for, so the
    CPU of a process pool lands in the stage that shuts the pool down; a pool that outlives the
    run (one passed in by the caller) is not counted at all.

    Examples
    --------
    >>> clock = StageClock()
    >>> _ = sum(range(1000))
    >>> clock.lap("count")
    >>> times = clock.to_dict()
    >>> sorted(times) == ["count", "total"] and times["count"]["start_s"] == 0.0
    True
    >>> sorted(times["count"])
    ['children_cpu_s', 'cpu_s', 'start_s', 'wall_s']
    """

    def __init__(self) -> None:
        self._start = self._last = _now()
        self.stages: dict[str, dict[str, float]] = {}
        """Stage name to its ``start_s`` and :data:`CLOCKS`, seconds, in the order the stages
        ended."""

    def lap(self, stage: str) -> None:
        """End ``stage`` now (a stage timed twice adds up, and keeps its first start)."""
        now = _now()
        start = {"start_s": self._last[0] - self._start[0]}
        spent = self.stages.setdefault(stage, {**start, **dict.fromkeys(CLOCKS, 0.0)})
        for key, a, b in zip(CLOCKS, self._last, now, strict=True):
            spent[key] += b - a
        self._last = now

    def to_dict(self, digits: int = 3) -> dict[str, dict[str, float]]:
        """JSON-safe times by stage, rounded to ``digits``, with the ``"total"`` from the start
        to the last lap."""
        out = {s: {k: round(v, digits) for k, v in c.items()} for s, c in self.stages.items()}
        total = zip(CLOCKS, self._start, self._last, strict=True)
        out["total"] = {"start_s": 0.0, **{key: round(b - a, digits) for key, a, b in total}}
        return out
