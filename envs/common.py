"""What the step environments share besides their actions: argument checks and the render canvas."""

from __future__ import annotations

import numpy as np

from nozzlepath.cspace.nozzle import Nozzle
from nozzlepath.errors import ParameterError
from nozzlepath.surface.zmap import ZMap


def checked_render_mode(render_mode, modes) -> str | None:
    """``render_mode`` if it is None or one of ``modes``; ParameterError otherwise."""
    if render_mode is not None and render_mode not in modes:
        raise ParameterError(f"render_mode must be None or one of {modes}, got {render_mode!r}")
    return render_mode


def checked_surfaces(surfaces, none_means: str) -> tuple | None:
    """``surfaces`` as a non-empty tuple of ZMaps, or None; ParameterError otherwise (``none_means``: what None is)."""
    if surfaces is None:
        return None
    surfaces = tuple(surfaces)
    if not surfaces or not all(isinstance(s, ZMap) for s in surfaces):
        raise ParameterError(f"surfaces must be a non-empty sequence of nozzlepath.ZMap (None: {none_means})")
    return surfaces


def checked_nozzle(nozzle) -> Nozzle:
    """``nozzle``, or ``Nozzle()`` for None; ParameterError for anything but a Nozzle."""
    if nozzle is None:
        return Nozzle()
    if not isinstance(nozzle, Nozzle):
        raise ParameterError(f"nozzle must be a nozzlepath.Nozzle, got {type(nozzle).__name__}")
    return nozzle


def render_figure():
    """(figure, canvas) of an 8 x 3.2 in, 80 dpi frame, without pyplot."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 3.2), dpi=80)
    return fig, FigureCanvasAgg(fig)


def rgb_frame(canvas) -> np.ndarray:
    """The drawn canvas as an (h, w, 3) uint8 frame."""
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
