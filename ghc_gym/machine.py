"""The machine a run is on: its description (stored with results) and one-thread BLAS pools."""

from __future__ import annotations

import importlib.metadata
import os
import platform
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["THREAD_VARIABLES", "limit_threads", "machine_info"]

#: Variables pinning BLAS and OpenMP pools to one thread (small matrices: threads only add overhead).
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")


def limit_threads() -> None:
    """Pin BLAS, OpenMP and torch to one thread in this process (and the processes it starts)."""
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:  # pragma: no cover - the variables above still apply to new processes
        pass
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def machine_info(packages: Sequence[str]) -> dict:
    """CPU, cores, Python, package versions, thread settings and load of this machine."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for package in packages:
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "packages": versions,
        "thread_env": {k: v for k, v in os.environ.items() if k.endswith("_NUM_THREADS")},
        "load_average_1_5_15_min": list(os.getloadavg()),  # at the end of the run: other load skews timings
    }
