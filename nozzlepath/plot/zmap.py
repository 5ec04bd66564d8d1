"""Figure of a Z-map made from an input file: heights over XY, and a mesh's footprint outline."""

from __future__ import annotations

import numpy as np


def zmap_figure(zmap, *, outline=None, title="Z-map"):
    """A matplotlib Figure of the Z-map's heights (NaN blank); ``outline``: (n, 2) XY rings (mm) drawn on top."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend stays as it is

    x0, x1, y0, y1 = zmap.extent_mm
    h = zmap.spacing_mm
    fig = Figure(figsize=(7.5, 6), layout="constrained")
    ax = fig.subplots()
    im = ax.imshow(zmap.z, origin="lower", extent=(x0 - h / 2, x1 + h / 2, y0 - h / 2, y1 + h / 2), cmap="viridis")
    fig.colorbar(im, ax=ax, shrink=0.85, label="height (mm)")
    for k, ring in enumerate(outline or ()):
        ring = np.asarray(ring)
        ax.plot(ring[:, 0], ring[:, 1], "r-", linewidth=0.8, label="mesh footprint" if k == 0 else None)
    if outline:
        ax.legend(loc="upper right", fontsize=8)
    ny, nx = zmap.shape
    ax.set_title(f"{title}: {nx} x {ny} at {h:g} mm, {zmap.part_area_mm2:.1f} mm^2 of material")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal")
    return fig
