"""nozzlepath: collision-free non-planar toolpaths for point-based 3-D printers, from a Z-map."""

from .cspace import NLSurface, inverse_tool_offset, nl_surface
from .errors import (
    GCodeError,
    InputError,
    NozzleError,
    NozzlePathError,
    ParameterError,
    SurfaceError,
    UnprintableError,
)
from .nozzle import Nozzle, load_nozzle
from .zmap import ZMap, load_zmap

__version__ = "0.1.0"

__all__ = [
    "GCodeError", "InputError", "NLSurface", "Nozzle", "NozzleError", "NozzlePathError", "ParameterError",
    "SurfaceError", "UnprintableError", "ZMap", "__version__", "inverse_tool_offset", "load_nozzle",
    "load_zmap", "nl_surface",
]
