"""Reference runs computed where their floating-point results do not depend on the CPU model.

OpenBLAS and numpy choose their kernels for the CPU at import, and their last
bits differ between, say, an AVX-512 Xeon and a Zen 5: a filter run over a
hundred steps amplifies that past 1e-12 (CKF and EnKF reached 2e-9 from the
same code). So the reference files in ``tests/data`` are both written and
checked in a subprocess with :data:`PINNED_ENVIRONMENT`: OpenBLAS's Haswell
kernels and numpy's AVX-512 loops switched off, which every x86-64 machine
with AVX2 runs alike. Tests comparing against them skip elsewhere.

``python tests/pinned_references.py write MODULE`` rewrites MODULE's reference
file (MODULE is a test module with ``REFERENCE`` and ``reference_runs()``).
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

TESTS = Path(__file__).resolve().parent
#: OpenBLAS's AVX2 kernels on any x86-64 CPU, and numpy without its AVX-512 dispatch targets.
PINNED_ENVIRONMENT = {
    "OPENBLAS_CORETYPE": "Haswell",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_NUM_THREADS": "1",
}
#: Mark for tests that compare with a pinned reference.
needs_pinned_arithmetic = pytest.mark.skipif(
    platform.machine() not in ("x86_64", "AMD64"), reason="the references are pinned to x86-64 AVX2 arithmetic"
)


def flat_estimate(estimator: object) -> np.ndarray:
    """An estimator's mean and covariance as one row (12,), as the reference files store each step."""
    estimate = estimator.estimate()  # type: ignore[attr-defined]
    return np.concatenate((estimate.mean, estimate.cov.ravel()))


def _call(module: str, out: Path) -> None:
    code = (
        "import importlib, sys; import numpy as np; sys.path.insert(0, sys.argv[1]); "
        "np.savez(sys.argv[3], **importlib.import_module(sys.argv[2]).reference_runs())"
    )
    subprocess.run(
        [sys.executable, "-c", code, str(TESTS), module, str(out)],
        env={**os.environ, **PINNED_ENVIRONMENT},
        check=True,
        capture_output=True,
    )


def pinned_runs(module: str) -> dict[str, np.ndarray]:
    """``module.reference_runs()`` computed in the pinned environment: ``{key: array}``."""
    with tempfile.TemporaryDirectory() as directory:
        out = Path(directory) / "runs.npz"
        try:
            _call(module, out)
        except subprocess.CalledProcessError as error:
            raise AssertionError(f"the pinned run of {module} failed:\n{error.stderr.decode()}") from None
        with np.load(out) as data:
            return {key: data[key] for key in data.files}


def pinned_runs_fixture(module: str):
    """A module-scoped pytest fixture holding :func:`pinned_runs` of ``module`` (computed once per module)."""

    @pytest.fixture(scope="module")
    def runs() -> dict[str, np.ndarray]:
        return pinned_runs(module)

    return runs


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] != "write":
        raise SystemExit("usage: python tests/pinned_references.py write MODULE")
    sys.path.insert(0, str(TESTS))
    target = __import__(sys.argv[2]).REFERENCE
    np.savez_compressed(target, **pinned_runs(sys.argv[2]))
    print(f"wrote {target}")
