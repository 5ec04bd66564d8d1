"""The memory a verb's work needs, estimated from its grid before the work, against the memory the machine has
free: a job too large is refused with the sizes before it starts, not a ``MemoryError`` inside it."""

from __future__ import annotations

import resource

from .errors import InputError

#: Peak memory of an NL-surface (``check``, ``ito``) per grid node, bytes: the slope of the peak resident memory
#: between 1000 x 1000 and 2000 x 2000 random Z-maps was 133 B/node for ``check`` and 93 for ``ito`` (one shared
#: 2-core machine, /usr/bin/time); rounded up.
NL_SURFACE_BYTES_PER_NODE = 150
#: Peak memory of making a Z-map (``zmap``, and every verb's surface) per grid node, bytes: 26 B/node measured
#: between 1000^2 and 4473^2 nodes of a 2-triangle STL (heights, the envelope's work, the .npz written); rounded up.
GRID_BYTES_PER_NODE = 32
#: Peak memory of reading a height image per pixel, bytes: 32 B/pixel measured for 8-bit grey PNGs of 3000^2 and
#: 6000^2 pixels (the decoded pixels, the float64 values and heights, the Z-map written); doubled for colour and
#: 16-bit channels.
IMAGE_BYTES_PER_PIXEL = 64
#: Peak memory of reading a binary STL per triangle, bytes: 443 B measured between 1 M and 2 M random triangles
#: (the file's bytes, trimesh's arrays, the float64 triangles, the open-edge count); rounded up.
MESH_BYTES_PER_STL_TRIANGLE = 550
#: Peak memory of reading a mesh per byte of its file (a 3MF's: inflated), bytes, by format; measured between
#: 200 k and 400 k random triangles: ASCII STL 7.7, OBJ 5.5, binary PLY 14.5, OFF 12.3, 3MF 15.6; rounded up.
MESH_BYTES_PER_FILE_BYTE = {"stl_ascii": 10, "obj": 7, "ply": 18, "off": 15, "3mf": 20}

#: Peak memory of ``simulate`` per node of the design's grid, bytes: 146 B/node measured between 1001^2 and 2001^2
#: flat designs covered by 4000 diagonal beads (H, its owner, the error, interior and over-fill maps, the
#: collision grid over the same box); the collision grid's own share is :data:`COLLISION_BYTES_PER_NODE`.
SIM_BYTES_PER_DESIGN_NODE = 120
#: Peak memory of the collision check per node of its grid (the beads' box): the max-pyramid (8 B and a third)
#: and three column sums (24 B), rounded up.
COLLISION_BYTES_PER_NODE = 40
#: Peak memory of reading G-code per byte of the file: 233 B per 28-byte move measured (4000 vs 16000 moves, 8.3 B
#: per byte) and 16.5 B per byte seen on a 50 MB file of the hardening round; rounded up.
GCODE_BYTES_PER_FILE_BYTE = 20


def free_memory_bytes() -> int | None:
    """The memory the machine can give without swapping (``MemAvailable`` of /proc/meminfo), bytes; None where
    the system does not say."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def address_space_left_bytes() -> int | None:
    """The address space this process may still map under its limit (``ulimit -v``, RLIMIT_AS) less what it maps
    now (/proc/self/statm), bytes; None without a limit or where the system does not say."""
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft == resource.RLIM_INFINITY:
        return None
    try:
        with open("/proc/self/statm") as fh:
            mapped = int(fh.read().split()[0]) * resource.getpagesize()
    except (OSError, ValueError, IndexError):
        return None
    return max(soft - mapped, 0)


def require_memory(need_bytes: float, what: str, hint: str) -> None:
    """InputError when ``need_bytes`` (the estimate of ``what``) exceed the free memory or the address space left
    under the process's limit; ``hint`` says what fits."""
    for free, where in ((free_memory_bytes(), "this machine has free"),
                        (address_space_left_bytes(), "left under this process's address-space limit (ulimit -v)")):
        if free is not None and need_bytes > free:
            raise InputError(f"{what} needs about {need_bytes / 2**30:.3g} GiB, more than the {free / 2**30:.3g} GiB "
                             f"{where}; {hint}")
