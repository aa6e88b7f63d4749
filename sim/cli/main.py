"""The ``roughnav`` command line.

Each command group lives in its own module of :mod:`sim.cli`; a module exposes
``register(subparsers)``, which adds its parsers and sets ``func`` on them. Command modules
import their heavy dependencies inside the functions they run, so ``roughnav --help`` is fast.

Every :class:`learch.errors.RoughnavError` (and every ``OSError`` about a file) that reaches this
edge is printed as one line on stderr, and the process exits with status 2. The line is really
one: the error's text is folded onto one line, and the Python warnings a command raises (NumPy's
``RuntimeWarning`` s among them) are held back and logged at debug level, never printed before
it. ``SIGTERM`` stops a command as ``SIGINT`` does: its cleanup runs (staged output removed,
worker processes stopped), one line says so, and the exit status is 143 (130 for ``SIGINT``).
Further ``SIGTERM`` s during that cleanup are ignored. An interrupt that Python could not raise
where it landed (in a weak reference's callback or a ``__del__``) is raised again at once
instead of being lost.
"""

from __future__ import annotations

import _thread
import argparse
import contextlib
import importlib
import logging
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from importlib.metadata import PackageNotFoundError, version

from learch.errors import RoughnavError

COMMAND_MODULES = (
    "sim.cli.world",
    "sim.cli.scan",
    "sim.cli.demos",
    "sim.cli.train",
    "sim.cli.evaluate",
    "sim.cli.simulate",
    "sim.cli.navigate",
    "sim.cli.review",
    "sim.cli.calibrate",
    "sim.cli.demo",
)
"""Modules that register subcommands, in the order ``--help`` lists them."""

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143

log = logging.getLogger("sim.cli")


class Terminated(KeyboardInterrupt):
    """``SIGTERM``, raised as an interrupt so that every cleanup an interrupt runs runs too."""


class _Interrupts:
    """The state of :func:`_sigterm_as_interrupt` (see :func:`_on_signal`)."""

    def __init__(self) -> None:
        self.lock = threading.RLock()  # the handler may run while the main thread holds it
        self.terminating = False
        """A ``SIGTERM`` came: later ones are ignored while the cleanup runs."""
        self.again: int | None = None
        """The signal whose exception was lost, to be raised again."""
        self.in_hook = False
        """The main thread runs :func:`_on_unraisable`'s hook: nothing raised there propagates."""


_interrupts = _Interrupts()
_RETRY_S = 0.05


def _on_signal(signum: int, frame) -> None:
    """``SIGTERM`` raises :class:`Terminated` (once), ``SIGINT`` ``KeyboardInterrupt``."""
    kind = Terminated if signum == signal.SIGTERM else KeyboardInterrupt
    state = _interrupts
    with state.lock:
        if state.in_hook:  # it could not propagate: raise it once out of the hook
            state.again = signum
            return
        if state.again == signum:  # raising again one that was lost
            state.again = None
            raise kind
    if signum == signal.SIGTERM:
        if state.terminating:  # one is enough: let the cleanup finish
            return
        state.terminating = True
    raise kind


def _raise_again() -> None:
    """Signal the main thread until the lost interrupt has been raised there."""
    while True:
        time.sleep(_RETRY_S)
        with _interrupts.lock:
            if _interrupts.again is None:
                return
            _thread.interrupt_main(_interrupts.again)


def _on_unraisable(previous):
    """A ``sys.unraisablehook`` that raises lost interrupts again.

    Python runs a signal handler wherever the main thread next checks for signals, and that may
    be inside a weak reference's callback or a ``__del__``, where an exception cannot propagate:
    Python prints it ("Exception ignored in ...") and goes on, and the run would ignore its
    ``SIGTERM`` or ``SIGINT``. This hook takes such an interrupt instead and has it raised
    again: another thread signals the main thread (``_thread.interrupt_main``) until the
    handler has raised it where it propagates.
    """

    def hook(unraisable) -> None:
        exc = unraisable.exc_value
        if not isinstance(exc, KeyboardInterrupt):
            previous(unraisable)
            return
        signum = signal.SIGTERM if isinstance(exc, Terminated) else signal.SIGINT
        state = _interrupts
        with state.lock:
            state.in_hook, state.again = True, signum
        try:
            log.debug("%s lost where it could not propagate; raising it again", signum.name)
            threading.Thread(target=_raise_again, name="raise-again", daemon=True).start()
        finally:
            with state.lock:
                state.in_hook = False

    return hook


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    state = _interrupts
    state.terminating, state.again, state.in_hook = False, None, False
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    previous_hook = sys.unraisablehook
    sys.unraisablehook = _on_unraisable(previous_hook)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        sys.unraisablehook = previous_hook


def one_line(text: object) -> str:
    """``text`` on one line: every run of whitespace, newlines included, as one space."""
    return " ".join(str(text).split())


def _version() -> str:
    try:
        return version("roughnav")
    except PackageNotFoundError:
        return "unknown"


class OneLineErrorParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line on stderr, then exit status 2."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser, with every command module that is present registered."""
    parser = OneLineErrorParser(
        prog="roughnav",
        description=(
            "Learn rough-terrain cost functions from demonstrations (LEARCH over CGA features) "
            "and check the planned paths in MuJoCo physics."
        ),
    )
    parser.add_argument("--version", action="version", version=f"roughnav {_version()}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 success, 2 bad input, 130 or 143 stopped)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error already printed
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    with warnings.catch_warnings(record=True) as caught:
        code = _run(args)
    for warning in caught:
        log.debug(
            "%s:%d: %s: %s",
            warning.filename,
            warning.lineno,
            warning.category.__name__,
            one_line(warning.message),
        )
    return code


def _run(args: argparse.Namespace) -> int:
    try:
        with _sigterm_as_interrupt():
            return int(args.func(args) or 0)
    except RoughnavError as exc:
        print(f"roughnav: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"roughnav: error: {where}{one_line(exc.strerror or exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Terminated:
        print("roughnav: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("roughnav: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
