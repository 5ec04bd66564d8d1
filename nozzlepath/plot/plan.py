"""The plan's picture: NL-points and NL-lines over the surface (paper Figs. 11/12) and E per NL-point (Fig. 13)."""

from __future__ import annotations

import numpy as np

from ..paths.toolpath import Toolpath
from ..surface.zmap import ZMap

# Draw at most this many surface grid lines per axis and this many NL-points as dots.
_SURFACE_LINES = 60
_MAX_DOTS = 20000
_FIRST_POINTS = 100


def plot_plan(toolpath: Toolpath, zmap: ZMap):
    """A matplotlib Figure (no pyplot state): 3-D paths over the surface, E over XY, E per NL-point."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 5), layout="constrained")
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    step = max(1, max(zmap.shape) // _SURFACE_LINES)
    x, y = np.meshgrid(zmap.x_mm[::step], zmap.y_mm[::step])
    ax3.plot_wireframe(x, y, zmap.z[::step, ::step], color="0.75", linewidth=0.4)
    pts = np.concatenate([p.points for p in toolpath.passes])
    e = np.concatenate([p.e for p in toolpath.passes])
    for p in toolpath.passes:
        ax3.plot(*p.points.T, "r--", linewidth=0.5)
    every = max(1, pts.shape[0] // _MAX_DOTS)
    ax3.scatter(*pts[::every].T, s=1.5, c="b", depthshade=False)
    ax3.set(xlabel="x (mm)", ylabel="y (mm)", zlabel="z (mm)", title="NL-points (blue) and NL-lines (red)")
    ax3.set_box_aspect(None, zoom=0.85)  # keep the z label inside the panel

    ax2 = fig.add_subplot(1, 3, 2)
    sc = ax2.scatter(pts[::every, 0], pts[::every, 1], c=e[::every], s=2, cmap="viridis")
    fig.colorbar(sc, ax=ax2, label="extruder position E (mm)")
    ax2.set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal", title="E at each NL-point")

    ax1 = fig.add_subplot(1, 3, 3)
    n = min(_FIRST_POINTS, e.size)
    ax1.plot(np.arange(n), e[:n], ".-", linewidth=0.8)
    ax1.set(xlabel="NL-point", ylabel="E (mm)", title=f"E over the first {n} NL-points")
    return fig
