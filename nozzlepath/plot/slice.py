"""The sliced part's picture: a cross-section through the beads (planar layers and curved shells) and the top shell."""

from __future__ import annotations

import numpy as np

from ..surface.zmap import ZMap

#: Beads are sampled this far apart (mm) along their segments for the cross-section.
_SAMPLE_MM = 0.05
#: Colour per feature (planar layers in blues and greys, shells in warm colours).
_COLOURS = {"external_perimeter": "tab:blue", "perimeter": "tab:cyan", "solid_infill": "tab:gray",
            "infill": "silver", "skin_perimeter": "tab:purple", "skin": "tab:orange", "top_skin": "tab:red"}


def _section(runs, y_mm: float):
    """Per feature: (x, z_top, height) samples of the beads whose centre line passes within half a width of y."""
    out: dict = {}
    for r in runs:
        a, b = r.points[:-1], r.points[1:]
        n = np.maximum(1, np.ceil(np.hypot(*(b - a)[:, :2].T) / _SAMPLE_MM).astype(int))
        seg = np.repeat(np.arange(len(a)), n)
        t = (np.concatenate([np.arange(k) for k in n]) + 0.5) / n[seg]
        p = a[seg] + t[:, None] * (b - a)[seg]
        near = np.abs(p[:, 1] - y_mm) <= 0.5 * r.width_mm
        if near.any():
            xs, zs, hs = out.setdefault(r.feature, ([], [], []))
            xs.append(p[near, 0])
            zs.append(p[near, 2])
            hs.append(r.height_mm[seg[near]])
    return {f: tuple(np.concatenate(v) for v in vals) for f, vals in out.items()}


def plot_slice(part, zmap: ZMap, *, y_mm: float | None = None):
    """A matplotlib Figure (no pyplot state): the section at ``y_mm`` (default the middle row), the top shell and
    the top's regions.

    Left: every bead crossing the section as a vertical bar from its bottom to its top, coloured by
    feature, over the design surface; middle: the top shell's runs in plan view; right: where the top is
    conformal and where planar, each planar node coloured by the head part that kept the head from it
    (:mod:`nozzlepath.paths.part.regions`).
    """
    from matplotlib.figure import Figure

    y = float(zmap.y_mm[zmap.shape[0] // 2]) if y_mm is None else float(y_mm)
    fig = Figure(figsize=(20, 5.5), layout="constrained")
    ax = fig.add_subplot(1, 3, 1)
    for feature, (x, z, h) in sorted(_section(part.runs, y).items()):
        ax.vlines(x, z - h, z, colors=_COLOURS[feature], linewidth=0.6, label=feature)
    i = int(np.argmin(np.abs(zmap.y_mm - y)))
    ax.plot(zmap.x_mm, zmap.z[i], "k-", linewidth=0.8, label="design surface")
    ax.set(xlabel="x (mm)", ylabel="z (mm)",
           title=f"section at y = {y:.2f} mm: {part.n_layers} planar layers, {part.n_shells} shells")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)

    ax2 = fig.add_subplot(1, 3, 2)
    top = [r for r in part.runs if r.shell == part.n_shells]
    for r in top:
        ax2.plot(r.points[:, 0], r.points[:, 1], "-", color=_COLOURS[r.feature], linewidth=0.4)
    ax2.axhline(y, color="k", linewidth=0.6, linestyle="--")
    ax2.set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal",
            title=f"top shell: {len(top)} runs (dashed: the section)")
    _regions(fig.add_subplot(1, 3, 3), part, zmap)
    return fig


def _regions(ax, part, zmap: ZMap) -> None:
    """The top's regions in plan view: conformal in one colour, planar by the part that forced it."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    reg = part.regions
    code = np.where(zmap.mask, 0.0, np.nan)
    labels = [("conformal shells", "tab:green")]
    if reg is not None and reg.hybrid and not part.params.allow_unprintable:
        cycle = ["tab:red", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "gold"]
        for k in np.unique(reg.planar_part[reg.planar_part >= 0]).tolist():
            labels.append((f"planar: {reg.names[k]}", cycle[(len(labels) - 1) % len(cycle)]))
            code[reg.planar_part == k] = len(labels) - 1
    share = reg.to_dict()["conformal_share"] if reg is not None and not part.params.allow_unprintable else 1.0
    h = zmap.spacing_mm
    extent = (zmap.x_mm[0] - h / 2, zmap.x_mm[-1] + h / 2, zmap.y_mm[0] - h / 2, zmap.y_mm[-1] + h / 2)
    ax.imshow(code, origin="lower", extent=extent, cmap=ListedColormap([c for _, c in labels]), vmin=-0.5,
              vmax=len(labels) - 0.5, interpolation="nearest")
    ax.legend(handles=[Patch(color=c, label=t) for t, c in labels], loc="upper left", bbox_to_anchor=(1.0, 1.0),
              fontsize=7)
    ax.set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal", title=f"top: {100 * share:.1f} % conformal")
