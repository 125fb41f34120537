"""Prove a memory bound without allocating it: run code in a fresh interpreter under an address-space limit.

:func:`run_limited` runs ``setup`` (imports, inputs), then caps the process's
address space (``RLIMIT_AS``) at what it has mapped so far plus ``budget``,
then runs ``body``. Code that would allocate beyond the budget gets a
``MemoryError`` there instead of taking the machine's memory, so a test can
assert that a bound holds by asserting that the body succeeds.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

#: Default budget above what setup has mapped: far below the allocations the tests guard against (GBs).
BUDGET = 384 * 2**20

_PRELUDE = """
import resource
def _mapped():
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
"""

_LIMIT = """
_limit = _mapped() + {budget}
resource.setrlimit(resource.RLIMIT_AS, (_limit, _limit))
"""

needs_rlimit = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="address-space limits (RLIMIT_AS, /proc) are Linux-only"
)


def run_limited(setup: str, body: str, budget: int = BUDGET, cwd: str | None = None) -> subprocess.CompletedProcess:
    """Run ``setup``, then ``body`` with at most ``budget`` more bytes of address space; returns the process."""
    code = "\n".join((_PRELUDE, textwrap.dedent(setup), _LIMIT.format(budget=int(budget)), textwrap.dedent(body)))
    environment = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=cwd, env=environment
    )
