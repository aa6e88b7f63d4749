"""What a rollout can end in, what its trace holds, and how both are drawn: one definition.

Every verdict, trace key and verdict colour used by :mod:`sim.rollout`, :mod:`sim.batch`, the
report, the figures and the rerun recording comes from here.

>>> VERDICTS[0], verdict_hex("reached")
('reached', '#28c83c')
"""

from __future__ import annotations

__all__ = [
    "FAILURE_CLASSES",
    "FAILURE_COLOURS",
    "TRACE_KEYS",
    "VERDICTS",
    "VERDICT_COLOURS",
    "verdict_hex",
]

VERDICTS = ("reached", "stuck", "flipped", "timeout", "left_map", "unstable", "error")
"""Every verdict a rollout can carry, in the order tables list them. ``error`` is given only to a
rollout whose worker raised or died."""

TRACE_KEYS = ("t", "pos", "quat_wxyz", "speed", "tilt", "wheel_torque", "energy", "distance")
"""Keys of a rollout's trace (:attr:`sim.rollout.Rollout.trace`)."""

VERDICT_COLOURS: dict[str, tuple[int, int, int]] = {
    "reached": (40, 200, 60),
    "stuck": (255, 150, 0),
    "flipped": (230, 30, 30),
    "timeout": (240, 220, 0),
    "left_map": (170, 80, 230),
    "unstable": (255, 0, 200),
    "error": (128, 128, 128),
}
"""RGB colour (0–255) of each verdict, in figures, recordings and the verdict log alike."""

FAILURE_CLASSES = ("start", "vegetation", "slope", "rock", "control")
"""Why a rollout failed (:func:`sim.failures.explain_failure`), in the order tables list them."""

FAILURE_COLOURS = {
    "start": "#808080",
    "vegetation": "#2ca02c",
    "slope": "#d62728",
    "rock": "#1f77b4",
    "control": "#ff7f0e",
}
"""The colour of each failure class in the failure maps."""


def verdict_hex(verdict: str) -> str:
    """The colour of ``verdict`` as ``#rrggbb`` (matplotlib's form); unknown verdicts are grey."""
    r, g, b = VERDICT_COLOURS.get(verdict, VERDICT_COLOURS["error"])
    return f"#{r:02x}{g:02x}{b:02x}"
