"""Hybrid tops: conformal shells where the head leaves the design, planar top layers elsewhere.

A node of the top is *conformal* where the head, standing on the C-space of the finished part, leaves the design
within the reach tolerance (:func:`nozzlepath.cspace.reach.reach_gap`: L - S <= tol, the flat tip face included),
and *planar* elsewhere: there the planar body goes on up to the design, each layer printed where
S >= z_k - h_k / 2 (:meth:`~nozzlepath.paths.part.slice_params.Staircase.layer_field`), as a planar slicer
rounds, so its top is within half a layer of S.

No region is left that is too small to print on its own:

* unreachable specks narrower than a bead width (``width_mm``) join the shells: their C-space is collision-free
  (every shell rides it), only their gap is over tol;
* conformal slivers narrower than ``min_region_mm`` (default three bead widths) join the planar top: a shell run
  there would be shorter than a few beads.

Both are binary openings (scipy.ndimage) by a disc of that diameter; the part's edge does not erode a
conformal region (outside the part counts as conformal for the opening). Each planar node is labelled by the
head part that keeps the face from it (:func:`nozzlepath.cspace.printability.part_field` at the face position
that leaves L there), or ``"small region"`` where only the cleaning made it planar.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ...cspace.nlsurface import NLSurface
from ...cspace.printability import part_field, part_names
from ...cspace.reach import face_footprint, face_position, reach_gap

#: Label of planar nodes the head could print conformally, made planar because their conformal region is small.
SMALL = "small region"
#: Default smallest conformal region, in bead widths.
MIN_REGION_WIDTHS = 3.0


@dataclass(frozen=True)
class TopRegions:
    """Where the top is conformal and where planar, and why.

    Attributes
    ----------
    conformal : (ny, nx) bool
        Part nodes printed by the shells.
    planar : (ny, nx) bool
        Part nodes printed by planar top layers (the rest of the part).
    planar_part : (ny, nx) int8
        Index into ``names`` of what made each planar node planar, -1 elsewhere.
    names : tuple of str
        The head's part names (:func:`~nozzlepath.cspace.printability.part_names`), then :data:`SMALL`.
    spacing_mm : float
        Grid spacing (mm).
    min_region_mm : float
        Smallest conformal region kept (mm).
    """

    conformal: np.ndarray
    planar: np.ndarray
    planar_part: np.ndarray
    names: tuple
    spacing_mm: float
    min_region_mm: float

    @property
    def hybrid(self) -> bool:
        """True where some of the top is planar."""
        return bool(self.planar.any())

    def to_dict(self) -> dict:
        """``conformal_share`` (of the part's nodes), ``planar_area_mm2``, ``planar_by_part_mm2`` (part name ->
        area, parts with none left out), ``min_region_mm``."""
        cell = self.spacing_mm**2
        nodes = int(self.conformal.sum() + self.planar.sum())
        by_part = {}
        for k, name in enumerate(self.names):
            n = int(np.count_nonzero(self.planar_part == k))
            if n:
                by_part[name] = n * cell
        return {"conformal_share": float(self.conformal.sum() / nodes) if nodes else None,
                "planar_area_mm2": float(self.planar.sum() * cell), "planar_by_part_mm2": by_part,
                "min_region_mm": self.min_region_mm}


def _disc(diameter_mm: float, spacing_mm: float) -> np.ndarray:
    return face_footprint(0.5 * diameter_mm, spacing_mm)


def top_regions(nls: NLSurface, tol_mm: float, width_mm: float, *, min_region_mm: float | None = None) -> TopRegions:
    """Split the top of ``nls.zmap`` (module docstring); ``nls`` is the C-space of the finished part's design.

    Parameters
    ----------
    nls : NLSurface
        The design's C-space with the full head.
    tol_mm : float
        Reach tolerance: the largest L - S a conformal node may have (mm).
    width_mm : float
        Bead width (mm): unreachable specks narrower than it join the shells.
    min_region_mm : float, optional
        Smallest conformal region kept (mm); default :data:`MIN_REGION_WIDTHS` bead widths.
    """
    zm = nls.zmap
    mask = zm.mask
    min_region = MIN_REGION_WIDTHS * width_mm if min_region_mm is None else float(min_region_mm)
    names = (*part_names(nls.nozzle), SMALL)
    bad = np.nan_to_num(reach_gap(nls), nan=0.0) > tol_mm
    if not bad.any():
        none = np.zeros(mask.shape, bool)
        return TopRegions(mask.copy(), none, np.full(mask.shape, -1, np.int8), names, zm.spacing_mm, min_region)
    h = zm.spacing_mm
    planar = ndimage.binary_opening(bad, structure=_disc(width_mm, h))
    keep = _disc(min_region, h)
    pad = keep.shape[0]
    free = np.pad(mask & ~planar | ~mask, pad, constant_values=True)
    conformal = ndimage.binary_opening(free, structure=keep)[pad:-pad, pad:-pad] & mask
    planar = mask & ~conformal
    label = np.full(mask.shape, -1, np.int8)
    label[planar] = len(names) - 1
    forced = planar & bad
    if forced.any():
        i, j = np.nonzero(forced)
        label[i, j] = part_field(nls)[face_position(nls, i, j)]
    return TopRegions(conformal, planar, label, names, h, min_region)
