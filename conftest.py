"""Pin the numeric kernels before anything in the test process loads numpy or torch.

The CLI and the tools pin them at start-up (:mod:`learch.numerics`), so a command run in a
subprocess computes with the same kernels on every x86-64 machine. A test process must do the
same, or on a processor with AVX-512 its in-process results differ from its subprocesses' in
the last bits, and the workers it forks inherit the difference.
"""

import sys

from learch.numerics import pin_at_startup

if "numpy" in sys.modules or "torch" in sys.modules:
    raise RuntimeError("numpy was loaded before the root conftest could pin its kernels")
pin_at_startup()
