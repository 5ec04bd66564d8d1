"""Stage 2, the C-space: nozzle geometry (``nozzle``), the exact inverse tool offset (``nlsurface``, with its
private kernels ``_pyramid`` and ``_certify``), point and segment queries for numba code (``field``) and the
printability check (``printability``)."""
