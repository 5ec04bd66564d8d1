"""Figures of a print simulation: design S, simulated top H and error H - S; error maps side by side."""

from __future__ import annotations

import numpy as np

from ..fileio import save_figure_atomic


def _figure(**kwargs):
    """A matplotlib Figure outside pyplot: no global state, the caller's backend left alone."""
    from matplotlib.figure import Figure

    return Figure(layout="constrained", **kwargs)


def _error_limit(errors) -> float:
    """Symmetric colour limit (mm): the largest 99th percentile of |H - S| over the maps, at least 1 um."""
    lim = 1e-3
    for e in errors:
        finite = np.abs(e[np.isfinite(e)])
        if finite.size:
            lim = max(lim, float(np.percentile(finite, 99)))
    return lim


def _axes_labels(ax):
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")


def simulation_figure(zmap, result, *, title: str | None = None):
    """A matplotlib Figure: S, H and H - S side by side (error colours symmetric, clipped at the 99th percentile).

    Parameters
    ----------
    zmap : ZMap
        The design surface S.
    result : SimulationResult
        From :func:`nozzlepath.sim.simulate.simulate` on the same grid.
    title : str, optional
        Figure title.
    """
    x0, x1, y0, y1 = zmap.extent_mm
    ext = (x0, x1, y0, y1)
    fig = _figure(figsize=(15, 4.6))
    axes = fig.subplots(1, 3)
    vmin, vmax = float(np.nanmin(zmap.z)), float(np.nanmax(zmap.z))
    for ax, data, name in ((axes[0], zmap.z, "design S (mm)"), (axes[1], result.height_mm, "simulated top H (mm)")):
        im = ax.imshow(data, origin="lower", extent=ext, vmin=vmin, vmax=vmax, cmap="viridis")
        fig.colorbar(im, ax=ax, shrink=0.85)
        ax.set_title(name)
    lim = _error_limit([result.error_mm])
    im = axes[2].imshow(result.error_mm, origin="lower", extent=ext, cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(im, ax=axes[2], shrink=0.85)
    interior = result.report["interior"]
    rms = interior["rms_mm"]
    axes[2].set_title("H - S (mm); interior RMS " + ("n/a" if rms is None else f"{rms:.4f} mm"))
    for ax in axes:
        _axes_labels(ax)
    if title:
        fig.suptitle(title)
    return fig


def plot_error_maps(zmap, errors: dict, path, *, title: str | None = None, ncols: int = 4) -> None:
    """Write a PNG of several H - S maps on one symmetric colour scale, ``ncols`` to a row.

    Parameters
    ----------
    zmap : ZMap
        The design surface (for the axes' extent).
    errors : dict of str -> (ny, nx) float, mm
        Panel title -> error map (NaN where uncovered or outside the part), in display order.
    path : str or path
        PNG to write (atomically).
    title : str, optional
        Figure title.
    ncols : int
        Panels per row (>= 1).
    """
    x0, x1, y0, y1 = zmap.extent_mm
    ext = (x0, x1, y0, y1)
    n = len(errors)
    cols = max(1, min(int(ncols), n))
    rows = -(-n // cols)
    fig = _figure(figsize=(3.6 * cols + 1.2, 3.5 * rows + 0.5))
    axes = fig.subplots(rows, cols, squeeze=False)
    lim = _error_limit(errors.values())
    im = None
    flat = axes.ravel()
    for ax, (name, err) in zip(flat, errors.items(), strict=False):
        im = ax.imshow(err, origin="lower", extent=ext, cmap="RdBu_r", vmin=-lim, vmax=lim)
        ax.set_title(name, fontsize=9)
        _axes_labels(ax)
    for ax in flat[n:]:
        ax.set_visible(False)
    fig.colorbar(im, ax=list(flat[:n]), shrink=0.85, label="H - S (mm)")
    if title:
        fig.suptitle(title)
    save_figure_atomic(fig, path)
