"""One header line for every benchmark: CPU, cores, load, numba's threading layer and thread count.

Kernel timings depend on all of them (README, "Threading"), so a table is only comparable with its machine line.
"""

from __future__ import annotations

import os
import platform


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo on Linux, else what platform reports)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_line() -> str:
    """'machine: <cpu>, 2 CPUs (2 usable), load 1.0 0.9 0.8; numba 0.68.1, workqueue, 2 threads; Python 3.11.7'."""
    import numba

    from nozzlepath._threading import describe

    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = " ".join(f"{v:.1f}" for v in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"
    return (f"machine: {cpu_model()}, {os.cpu_count()} CPUs ({usable} usable), load {load}; "
            f"numba {numba.__version__}, {describe()}; Python {platform.python_version()}")


def print_machine() -> None:
    """Print :func:`machine_line` and a blank line (a benchmark's first output)."""
    print(machine_line())
    print()
