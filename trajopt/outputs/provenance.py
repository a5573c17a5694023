"""Where a reference was made: the versions and the machine behind its numbers.

A solve's result depends on more than its settings. NumPy's OpenBLAS chooses
its kernels for the CPU, two kernels round a dot product differently, and the
last bits of the initial guess (its inverse kinematics, its finite-difference
velocities, the impact's hand solution) differ with them; IPOPT's path from
such a guess can end in another local optimum
(``benchmarks/roundoff_spread.py`` measures how far). Each reference records
what made it, so that a result can be reproduced bit for bit where the record
matches, and a difference explained where it does not.
"""

from __future__ import annotations

import os
import platform
from importlib import metadata
from pathlib import Path
from typing import Any

#: the distributions whose versions a reference records
PACKAGES = ("numpy", "casadi", "pymunk")

#: environment variables that change a solve's round-off
ROUNDOFF_VARIABLES = ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")


def cpu_model() -> str:
    """The CPU's model name (Linux's /proc/cpuinfo, else :func:`platform.processor`)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def numpy_blas() -> dict[str, Any]:
    """NumPy's BLAS as threadpoolctl reads it: library, version and the kernel
    architecture OpenBLAS chose for this CPU ({} where it cannot tell)."""
    try:
        import numpy  # noqa: F401  (loads the BLAS that threadpoolctl inspects)
        from threadpoolctl import threadpool_info
    except ImportError:
        return {}
    for lib in threadpool_info():
        if lib.get("user_api") == "blas" and "numpy" in str(lib.get("filepath", "")):
            return {
                key: lib[key]
                for key in ("internal_api", "version", "architecture", "num_threads")
                if key in lib
            }
    return {}


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def platform_record() -> dict[str, Any]:
    """The record stored as a reference's ``meta.platform``.

    ``python``, ``system``, ``machine`` and ``cpu``; ``packages`` (version of
    each of :data:`PACKAGES`); ``numpy_blas`` (:func:`numpy_blas`); and
    ``environment``, the round-off variables of :data:`ROUNDOFF_VARIABLES`
    that are set.
    """
    return {
        "python": platform.python_version(),
        "system": platform.system(),
        "machine": platform.machine(),
        "cpu": cpu_model(),
        "packages": {name: _version(name) for name in PACKAGES},
        "numpy_blas": numpy_blas(),
        "environment": {k: os.environ[k] for k in ROUNDOFF_VARIABLES if k in os.environ},
    }
