"""The documentation stays true to the code."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_cli_reference_is_current():
    done = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "cli_reference.py"), "--check"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, "docs/cli.md is stale: run python tools/cli_reference.py"


def test_readme_first_screen_has_the_two_commands():
    head = "\n".join((ROOT / "README.md").read_text().splitlines()[:25])
    assert "pip install -e . && roughnav demo" in head
    assert "pip install -e '.[test]' && pytest -q" in head


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "pip install -e '.[test]' && pytest -q" in ci


def test_every_command_module_is_documented_in_architecture():
    arch = (ROOT / "docs" / "architecture.md").read_text()
    from sim.cli.main import COMMAND_MODULES

    for module in COMMAND_MODULES:
        assert module.rsplit(".", 1)[1] in arch
