"""One entry point for every surface input: dispatch on the file's suffix to the reader that makes a ZMap."""

from __future__ import annotations

from .zmap import ZMap, load_zmap


def load_surface(path, **options) -> ZMap:
    """Read any supported surface file as a :class:`ZMap` (heights in mm).

    ``.npy``/``.npz`` Z-maps go to :func:`load_zmap` (option ``spacing_mm``).
    """
    return load_zmap(path, **options)
