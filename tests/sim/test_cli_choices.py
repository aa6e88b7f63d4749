"""The CLI spells out its option choices; they must equal the library's."""

import subprocess
import sys

from learch.costmodel import RULES
from learch.features import FEATURE_SPACES
from learch.regressors import REGRESSORS
from sim.commands import _common


def test_choices_match_the_library():
    assert _common.FEATURE_SPACES == FEATURE_SPACES
    assert _common.RULES == RULES
    assert _common.REGRESSORS == REGRESSORS


def test_building_the_parser_imports_neither_torch_nor_numba():
    code = (
        "import sys; from sim.cli import build_parser; build_parser(); "
        "print(sorted(m for m in ('torch', 'numba', 'mujoco', 'rerun') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
