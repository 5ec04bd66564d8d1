"""Figure of a printability check: design surface, NL-surface and gap field (the paper's Figure 9)."""

from __future__ import annotations

import numpy as np

from ..cspace.printability import gap_field, percent_text
from ..fileio import save_figure_atomic


def plot_gap(nls, report, path) -> None:
    """Write a PNG: S, z_NL and G = z_NL - S side by side, unreachable cells outlined."""
    save_figure_atomic(gap_figure(nls, report), path)


def gap_figure(nls, report):
    """The figure of :func:`plot_gap` (a matplotlib Figure, not saved)."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend stays as it is

    zm = nls.zmap
    x0, x1, y0, y1 = zm.extent_mm
    ext = (x0, x1, y0, y1)
    g = gap_field(nls)
    fig = Figure(figsize=(15, 4.6), layout="constrained")
    axes = fig.subplots(1, 3)
    vmin, vmax = np.nanmin(zm.z), np.nanmax(nls.z_nl)
    for ax, data, title in ((axes[0], zm.z, "design surface S (mm)"), (axes[1], nls.z_nl, "NL-surface z_NL (mm)")):
        im = ax.imshow(data, origin="lower", extent=ext, vmin=vmin, vmax=vmax, cmap="viridis")
        fig.colorbar(im, ax=ax, shrink=0.85)
        ax.set_title(title)
    gmax = max(float(np.nanmax(g)), report.tol_mm)
    im = axes[2].imshow(g, origin="lower", extent=ext, cmap="magma", vmin=0, vmax=gmax)
    fig.colorbar(im, ax=axes[2], shrink=0.85)
    bad = np.nan_to_num(g, nan=0.0) > report.tol_mm
    if bad.any():
        axes[2].contour(zm.x_mm, zm.y_mm, bad.astype(float), levels=[0.5], colors="cyan", linewidths=0.8)
    if report.max_gap_xy_mm is not None and not report.printable:
        axes[2].plot(*report.max_gap_xy_mm, "c+", markersize=12, label=f"max gap {report.max_gap_mm:.3f} mm")
        axes[2].legend(loc="upper right", fontsize=8)
    share = percent_text(report.unreachable_fraction)
    verdict = "printable" if report.printable else f"unprintable: {share} % unreachable"
    axes[2].set_title(f"gap G = z_NL - S (mm); {verdict}")
    for ax in axes:
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
    return fig
