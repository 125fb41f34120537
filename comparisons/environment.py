"""What machine and software a result was made with: one helper for the bench, the sweeps and the report.

:func:`package_versions` is stored in every results directory (``sweep.json``),
:func:`machine_info` is printed by ``filter-zoo bench`` and shown in the
report's reproducibility footer, so the three always describe the same things
the same way.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Sequence
from importlib import metadata
from typing import Any

#: Distributions whose versions results and timings depend on (``not installed`` when absent).
PACKAGES = (
    "filter-zoo",
    "numpy",
    "scipy",
    "filterpy",
    "pybullet",
    "numba",
    "pandas",
    "matplotlib",
    "jinja2",
    "tqdm",
    "pillow",
    "threadpoolctl",
    "dask",
    "distributed",
)
#: Environment variables that cap the threads of BLAS, OpenMP and numba pools.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
NOT_INSTALLED = "not installed"


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else :func:`platform.processor`)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def package_versions(packages: Sequence[str] = PACKAGES) -> dict[str, str]:
    """``{"python": version, package: version or "not installed", ...}`` in the order given."""
    versions = {"python": platform.python_version()}
    for package in packages:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = NOT_INSTALLED
    return versions


def load_average() -> float:
    """The 1-minute load average (NaN where the platform has none)."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def usable_cores() -> int:
    """Cores this process may run on (its affinity mask where the platform has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def thread_limits() -> dict[str, str]:
    """The thread caps in force: the environment variables set, and each loaded pool's thread count.

    Pools are read with :func:`threadpoolctl.threadpool_info` (BLAS and OpenMP
    libraries this process has loaded), keyed ``"<internal_api> threads"``.
    """
    from threadpoolctl import threadpool_info

    limits = {name: os.environ[name] for name in THREAD_VARIABLES if name in os.environ}
    for pool in threadpool_info():
        limits[f"{pool.get('internal_api', pool.get('prefix', 'pool'))} threads"] = str(pool.get("num_threads"))
    return limits


def machine_info(packages: Sequence[str] = PACKAGES) -> dict[str, Any]:
    """CPU model, core counts, load average, platform, thread caps and package versions.

    Returns
    -------
    dict
        ``cpu``, ``logical_cores``, ``usable_cores``, ``load_average_1min``,
        ``platform``, ``python``, ``threads`` (see :func:`thread_limits`) and
        ``versions`` (see :func:`package_versions`); JSON-serialisable.
    """
    return {
        "cpu": cpu_model(),
        "logical_cores": os.cpu_count(),
        "usable_cores": usable_cores(),
        "load_average_1min": load_average(),
        "platform": f"{platform.system()} {platform.release()} ({platform.machine()})",
        "python": platform.python_version(),
        "threads": thread_limits(),
        "versions": package_versions(packages),
    }
