"""`nozzlepath warmup`: compile and cache the numba kernels of the main job once, right after install.

numba compiles each kernel on its first call and caches the machine code (in ``__pycache__`` beside the sources,
or under ``NUMBA_CACHE_DIR``); a later process loads it. Compiling is the same work on any grid size, so this verb
runs ``slice --json`` (mesh in, the whole part, G-code for the default printer, the self-check's simulation and
collision check) on a small dome it makes as an STL in a temporary folder, and afterwards the first slice of a
real part loads every kernel instead of compiling it. It writes nothing outside that folder.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
import time

import numpy as np

from .common import EXIT_COLLISION, EXIT_OK

#: The warm-up part: the shipped dome's sphere (radius 60 mm), this wide (mm), on a grid this coarse (mm).
SIZE_MM, SPACING_MM = 16.0, 0.5


def add_parser(sub):
    p = sub.add_parser(
        "warmup",
        help="compile and cache the kernels of slice and simulate once, so the first real slice runs warm",
        description="Slice a small dome (made here, in a temporary folder) with --json, so that numba compiles "
        "and caches every kernel that slice and its self-check use. Run it once after installing; it takes what a "
        "first slice would have spent compiling (about a minute of CPU) and writes nothing else.",
    )
    return p


def dome_zmap():
    """The warm-up part as a ZMap: the middle ``SIZE_MM`` square of the shipped dome's sphere, 2.9-4 mm high."""
    from ..surface.zmap import ZMap

    x = np.arange(-SIZE_MM / 2, SIZE_MM / 2 + SPACING_MM / 2, SPACING_MM)
    return ZMap(np.sqrt(60.0**2 - np.add.outer(x**2, x**2)) - 56.0, SPACING_MM)


def run(args) -> int:
    from ..surface.stl import write_zmap_stl
    from . import main

    t0 = time.perf_counter()
    out, err = io.StringIO(), io.StringIO()
    with tempfile.TemporaryDirectory(prefix="nozzlepath-warmup-") as tmp:
        stl = os.path.join(tmp, "dome.stl")
        write_zmap_stl(stl, dome_zmap(), base_mm=1.0)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):  # the slice's own summary
            code = main(["slice", stl, "--spacing", str(SPACING_MM), "-o", os.path.join(tmp, "dome.gcode"),
                         "--json", os.path.join(tmp, "dome.json"), "--quiet"])
    # A self-check refusal (EXIT_COLLISION) comes after every kernel ran: the cache is as warm as after a success.
    if code not in (EXIT_OK, EXIT_COLLISION):
        sys.stderr.write(err.getvalue())
        return code
    print(f"warm: the kernels of slice and simulate are compiled and cached ({time.perf_counter() - t0:.1f} s)")
    return EXIT_OK
