"""numba's threading layer for nozzlepath's parallel kernels: chosen once, here, before the first parallel launch.

Default ``workqueue`` (numba's own pthreads pool, present with every numba): the other layers were measured to
fail a long-running process or a shared machine (README, "Start-up, threads and memory"):

- ``tbb`` (picked by numba wherever a system libtbb12 exists) leaks about 7 KB per parallel launch, 70-86 KB
  per ``nl_surface`` (numba issue 10225); an environment grew by 72 MB over 200,000 steps.
- ``omp`` (GNU libgomp) aborts a forked child that launches a kernel, and its spinning threads slowed the
  pyramids 50x on a busy 2-core machine.

``workqueue`` is not thread-safe (two Python threads launching at once abort the process), so every parallel
kernel is wrapped in :func:`serialized`: concurrent callers take turns, each launch still uses every thread.
A user's ``NUMBA_THREADING_LAYER`` or ``NUMBA_THREADING_LAYER_PRIORITY`` is left as given; a layer numba
already started (another library launched first) stays, as numba cannot change it.
"""

from __future__ import annotations

import functools
import os
import threading

import numba
from numba.np.ufunc import parallel as _parallel

DEFAULT_LAYER = "workqueue"
_USER_VARS = ("NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY")
_LOCK = threading.RLock()


def choose_layer() -> None:
    """Point numba at :data:`DEFAULT_LAYER` unless the user chose a layer or numba's threads already run."""
    if _parallel._is_initialized or any(v in os.environ for v in _USER_VARS):
        return
    numba.config.THREADING_LAYER = DEFAULT_LAYER


def serialized(kernel):
    """Wrap a ``parallel=True`` dispatcher: the layer is chosen before its launch, and launches take turns."""

    @functools.wraps(kernel, updated=())  # name and docstring; not the dispatcher's own state
    def launch(*args):
        with _LOCK:
            choose_layer()
            return kernel(*args)

    launch.dispatcher = kernel
    return launch


choose_layer()  # at import, so a kernel module that imports this module has set the layer before any launch


def describe() -> str:
    """'workqueue, 2 threads': the layer numba runs (or will start, and who chose it) and the kernels' threads."""
    choose_layer()
    layer = _parallel._threading_layer
    if layer is None:
        chosen = numba.config.THREADING_LAYER
        user = next((v for v in _USER_VARS if v in os.environ), None)
        layer = f"{chosen} (from {user})" if user else chosen
    return f"{layer}, {numba.get_num_threads()} threads"
