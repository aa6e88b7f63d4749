"""Building the CLI parser stays cheap: the option choices come from learch.names."""

import subprocess
import sys


def test_building_the_parser_imports_neither_torch_nor_numba():
    code = (
        "import sys; from sim.cli import build_parser; build_parser(); "
        "print(sorted(m for m in ('torch', 'numba', 'mujoco', 'rerun') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
