"""The ``roughnav`` command line: the dispatcher (:mod:`.main`), the helpers every command shares
(:mod:`._checks`), the checks, locks and staging of what commands write (:mod:`._outputs`) and
one module per command group."""

from sim.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
