"""The ``roughnav`` command line: the dispatcher (:mod:`.main`), the checks every command shares
(:mod:`._checks`) and one module per command group."""

from sim.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
