"""``SIGTERM`` and ``SIGINT`` stop a command even where Python cannot raise their exception.

A signal handler runs wherever the main thread next checks for signals. When that is inside a
weak reference's callback (or a ``__del__``), the exception is printed as "Exception ignored"
and dropped, and without :func:`sim.cli.main._on_unraisable` the command would go on as if it
had never been signalled (seen on ``roughnav demo``, where the fault tests then waited for it).
"""

from __future__ import annotations

import os
import signal
import sys
import time
import weakref

import pytest

from sim.cli.main import Terminated, _sigterm_as_interrupt


class _Thing:
    pass


def _signal_inside_a_callback(signum: int):
    """A weak reference whose callback sends ``signum`` and runs on, so that the handler runs
    inside the callback."""

    def callback(_ref) -> None:
        os.kill(os.getpid(), signum)
        deadline = time.monotonic() + 0.2
        while time.monotonic() < deadline:  # the handler runs at one of these checks
            pass

    thing = _Thing()
    return thing, weakref.ref(thing, callback)


def _wait(seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        time.sleep(0.01)


@pytest.mark.parametrize(
    ("signum", "raised"), [(signal.SIGTERM, Terminated), (signal.SIGINT, KeyboardInterrupt)]
)
def test_an_interrupt_lost_in_a_callback_is_raised_again(signum, raised, capfd):
    with pytest.raises(raised), _sigterm_as_interrupt():
        thing, ref = _signal_inside_a_callback(signum)
        started = time.monotonic()
        del thing  # the callback runs here, and with it the handler
        _wait(5.0)
    assert time.monotonic() - started < 2.0
    assert ref() is None
    assert "Exception ignored" not in capfd.readouterr().err


def test_a_second_sigterm_during_the_cleanup_is_ignored():
    cleaned = []
    with pytest.raises(Terminated), _sigterm_as_interrupt():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            _wait(5.0)
        finally:
            os.kill(os.getpid(), signal.SIGTERM)
            _wait(0.2)
            cleaned.append(True)
    assert cleaned == [True]


def test_other_unraisable_errors_still_reach_the_previous_hook(monkeypatch):
    seen = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: seen.append(u.exc_value))

    def callback(_ref) -> None:
        raise ValueError("from a callback")

    with _sigterm_as_interrupt():
        thing = _Thing()
        ref = weakref.ref(thing, callback)
        del thing
    assert ref() is None
    assert [type(e) for e in seen] == [ValueError]


def test_the_handler_and_the_hook_are_restored():
    handler, hook = signal.getsignal(signal.SIGTERM), sys.unraisablehook
    with _sigterm_as_interrupt():
        assert signal.getsignal(signal.SIGTERM) is not handler
    assert signal.getsignal(signal.SIGTERM) is handler
    assert sys.unraisablehook is hook
