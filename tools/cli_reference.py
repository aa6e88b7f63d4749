"""Write ``docs/cli.md`` from the CLI's own parsers, so the reference never drifts from the code.

Usage: ``python tools/cli_reference.py [--check]``. With ``--check`` nothing is written; the exit
status is 1 when ``docs/cli.md`` is out of date.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ["COLUMNS"] = "100"  # help text wraps the same on every terminal

from sim.cli import build_parser

DOC = Path(__file__).resolve().parents[1] / "docs" / "cli.md"

INTRO = """# CLI reference

Generated from the parsers by `python tools/cli_reference.py`; a test keeps it current.

Every command reports bad input as one line on stderr and exits with status 2, leaving no
partial output: files are written atomically, and run folders are built in a hidden sibling
folder and moved into place only when complete. An output file that exists, or a run folder that
exists and is not empty, is refused unless `--force` is given; an output that is one of the
command's inputs (under any spelling, or a hard link of it), or a run folder that holds an input,
is refused even with `--force`. A folder another run is writing is refused too (the run holds a
lock on it). `SIGTERM` stops a command as `SIGINT` does (exit status 143, and 130 for `SIGINT`):
its partial output and its worker processes go with it. Further `SIGTERM`s during that
cleanup are ignored, and a signal that lands where Python cannot raise it (inside a weak
reference's callback or a `__del__`) is raised again at once, not lost.
"""


def _walk(parser: argparse.ArgumentParser, name: str):
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _walk(sub, f"{name} {sub_name}")


def render() -> str:
    """The Markdown text of the CLI reference."""
    parts = [INTRO]
    for name, parser in _walk(build_parser(), "roughnav"):
        parser.prog = name
        parts.append(f"## `{name}`\n\n```text\n{parser.format_help().rstrip()}\n```\n")
    return "\n".join(parts)


def main() -> int:
    text = render()
    if "--check" in sys.argv[1:]:
        return 0 if DOC.is_file() and DOC.read_text() == text else 1
    DOC.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
