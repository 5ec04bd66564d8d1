"""Print simulation: the top surface H(x, y) that a G-code file leaves on the design's grid, and its error.

Deposition model (one rule for every slicer's G-code):

* every extruding move (filament laid down, :attr:`nozzlepath.gcode.read.Moves.deposit_mm` > 0, along a
  horizontal path) lays a bead along its segment, of the cross-section of :mod:`nozzlepath.deposit.bead`;
* the bead is the one deposit model's (:mod:`nozzlepath.deposit.beads`): its top follows the tip's height
  along the segment, level across its width, round at its sides, one bead along a continuous run;
* the bead's height comes from the filament it holds: area = filament volume / 3-D segment length,
  inverted through :func:`nozzlepath.deposit.bead.bead_height_mm` at the bead's width (a bead that would be
  taller than wide is capped at h = w and counted as ``overfull_moves``), unless a height is given;
* while fresh, each bead is squeezed under the nozzle's flat tip face (:mod:`nozzlepath.deposit.face`: the
  faces of the moves of the same run within the face's diameter of path after it; nothing with a point tip);
* H at a grid node is the highest (squeezed) bead top over it; nodes no bead reaches are uncovered (NaN).

Rasterisation (:func:`nozzlepath.deposit.beads.rasterise`) is a numba loop over segments; ties keep the
earlier move.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..checks import number, xy_pair
from ..cspace.nozzle import Nozzle
from ..deposit.bead import bead_height_mm, max_bead_area_mm2
from ..deposit.beads import Beads, rasterise
from ..deposit.face import continues_run, fresh_windows
from ..errors import GCodeError, ParameterError
from ..gcode.read import Moves
from ..limits import HEIGHT_MM, LENGTH_MM, POSITION_MM, WIDTH_MM
from ..surface.zmap import ZMap
from ..tolerances import LENGTH_EPS_MM
from .collision import check_collisions
from .defaults import DEFAULT_BEAD_WIDTH_MM, INTERIOR_MARGIN_MM


@dataclass(frozen=True)
class SimulationParams:
    """How G-code maps onto the design grid, and the bead it lays.

    Parameters
    ----------
    offset_mm : (float, float)
        G-code X, Y of grid node (0, 0) (as for ``plan``).
    z_offset_mm : float
        G-code Z of design height 0 (``plan`` adds it to every Z): design z = G-code Z - z_offset.
    bead_width_mm : float or None
        Bead width for every move (> 0); None: each move's ``;WIDTH:`` annotation, else
        :data:`DEFAULT_BEAD_WIDTH_MM`.
    bead_height_mm : float or None
        Bead height for every move (0 < h <= width); None: from the extruded volume.
    filament_diameter_mm : float
        Filament diameter (> 0) that turns E (mm of filament) into volume.
    interior_margin_mm : float
        Interior = part nodes at least this far (>= 0 mm) from the part's edge.
    """

    offset_mm: tuple[float, float] = (0.0, 0.0)
    z_offset_mm: float = 0.0
    bead_width_mm: float | None = None
    bead_height_mm: float | None = None
    filament_diameter_mm: float = 1.75
    interior_margin_mm: float = INTERIOR_MARGIN_MM

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        s("offset_mm", tuple(POSITION_MM.check("offset_mm", v) for v in xy_pair("offset_mm", self.offset_mm)))
        s("z_offset_mm", POSITION_MM.check("z_offset_mm", self.z_offset_mm))
        w = None if self.bead_width_mm is None else WIDTH_MM.check("bead_width_mm", self.bead_width_mm)
        h = None if self.bead_height_mm is None else HEIGHT_MM.check("bead_height_mm", self.bead_height_mm)
        if w is not None and h is not None and h > w:
            raise ParameterError(f"bead_height_mm must be in (0, bead width = {w}] mm, got {h}")
        s("bead_width_mm", w)
        s("bead_height_mm", h)
        s("filament_diameter_mm", number("filament_diameter_mm", self.filament_diameter_mm, low=0.0, low_open=True))
        s("interior_margin_mm", LENGTH_MM.check("interior_margin_mm", self.interior_margin_mm))


def shift_mm(params: SimulationParams) -> np.ndarray:
    """(3,) machine XYZ of the design frame's origin (grid node (0, 0) at design height 0), mm."""
    return np.array([params.offset_mm[0], params.offset_mm[1], params.z_offset_mm])


def beads_from_moves(moves: Moves, params: SimulationParams) -> Beads:
    """The bead each extruding move lays, mapped onto the grid's frame by ``params``' offsets (module docstring)."""
    idx = np.flatnonzero(moves.extruding)
    shift = shift_mm(params)
    start = moves.start_mm[idx] - shift
    end = moves.end_mm[idx] - shift
    if params.bead_width_mm is not None:
        width = np.full(idx.shape, params.bead_width_mm)
        width_source = "option"
    else:
        annotated = moves.width_mm[idx]
        has = np.isfinite(annotated)
        width = np.where(has, annotated, DEFAULT_BEAD_WIDTH_MM)
        width_source = "gcode ;WIDTH:" if has.all() and has.size else ("default" if not has.any() else "mixed")
    if params.bead_height_mm is not None:
        if np.any(params.bead_height_mm > width):
            raise ParameterError(f"bead height {params.bead_height_mm} mm exceeds the narrowest bead width "
                                 f"{float(width.min())} mm; a bead cannot be taller than wide")
        height = np.full(idx.shape, params.bead_height_mm)
        overfull = np.zeros(idx.shape, bool)
        height_source = "option"
    else:
        d_f = params.filament_diameter_mm
        filament_area = math.pi / 4.0 * d_f * d_f  # a product overflows to inf (overfull), ** raises
        area = moves.deposit_mm[idx] * filament_area / moves.length_3d_mm[idx]
        a_max = max_bead_area_mm2(width) if width.size else width
        overfull = area > a_max
        height = bead_height_mm(np.minimum(area, a_max), width)
        height_source = "volume"
    prev_dir, next_dir = _joints(idx, start, end)
    return Beads(idx, start, end, width, height, overfull, prev_dir, next_dir, width_source, height_source)


def _joints(idx, start, end):
    """Unit XY directions of the neighbouring bead at each joint of a continuous run, (0, 0) at free ends."""
    d = end[:, :2] - start[:, :2]
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    joined = continues_run(idx, start, end)
    prev_dir = np.zeros_like(unit)
    next_dir = np.zeros_like(unit)
    prev_dir[1:][joined] = unit[:-1][joined]
    next_dir[:-1][joined] = unit[1:][joined]
    return prev_dir, next_dir


def interior_mask(mask: np.ndarray, spacing_mm: float, margin_mm: float) -> np.ndarray:
    """(ny, nx) bool: part nodes at least ``margin_mm`` in from the part's edge (its outermost nodes).

    Measured to the nearest node outside the part (or beyond the grid's border) less one spacing.

    >>> interior_mask(np.ones((1, 7), bool), 1.0, 2.0).astype(int).tolist()
    [[0, 0, 0, 0, 0, 0, 0]]
    >>> interior_mask(np.ones((7, 7), bool), 1.0, 2.0)[3].astype(int).tolist()
    [0, 0, 1, 1, 1, 0, 0]
    """
    dist_cells = ndimage.distance_transform_edt(np.pad(mask, 1, constant_values=False))[1:-1, 1:-1]
    return mask & ((dist_cells - 1.0) * spacing_mm >= margin_mm - LENGTH_EPS_MM)


def local_peak_to_valley(error_mm: np.ndarray, valid: np.ndarray, window: int) -> np.ndarray:
    """(ny, nx) max - min of ``error_mm`` over the valid nodes of each ``window``-node square; NaN off ``valid``."""
    hi = ndimage.maximum_filter(np.where(valid, error_mm, -np.inf), size=window, mode="constant", cval=-np.inf)
    lo = ndimage.minimum_filter(np.where(valid, error_mm, np.inf), size=window, mode="constant", cval=np.inf)
    return np.where(valid, hi - lo, np.nan)


def error_metrics(error_mm: np.ndarray, region: np.ndarray, spacing_mm: float, scallop_window: int) -> dict:
    """Metrics of H - S over ``region`` (bool (ny, nx)); uncovered nodes are NaN in ``error_mm``.

    Keys (mm unless named): ``nodes``, ``uncovered_share`` (0..1), over covered nodes ``rms_mm``,
    ``mean_abs_mm``, ``mean_mm`` (signed), ``p95_abs_mm``, ``p99_abs_mm``, ``max_abs_mm``, ``min_mm``,
    ``max_mm``, ``volumetric_error_mm3`` (sum of ``|H - S|`` * spacing^2), and ``scallop_mm``: the median
    over covered nodes of the peak-to-valley of H - S in a ``scallop_window``-node square (about two
    bead widths: the groove between neighbouring beads, the sawtooth, or a stair step).
    Metrics of an empty or fully uncovered region are None.
    """
    nodes = int(region.sum())
    covered = region & np.isfinite(error_mm)
    e = error_mm[covered]
    out = {"nodes": nodes, "uncovered_share": (1.0 - e.size / nodes) if nodes else None}
    keys = ("rms_mm", "mean_abs_mm", "mean_mm", "p95_abs_mm", "p99_abs_mm", "max_abs_mm", "min_mm", "max_mm",
            "volumetric_error_mm3", "scallop_mm")
    if e.size == 0:
        out.update(dict.fromkeys(keys))
        return out
    a = np.abs(e)
    p95, p99 = np.percentile(a, [95, 99])
    pv = local_peak_to_valley(error_mm, covered, scallop_window)[covered]
    values = (np.sqrt(np.mean(e * e)), a.mean(), e.mean(), p95, p99, a.max(), e.min(), e.max(),
              float(a.sum()) * spacing_mm * spacing_mm, np.median(pv))
    out.update({k: float(v) for k, v in zip(keys, values, strict=True)})
    return out


@dataclass(frozen=True)
class SimulationResult:
    """What a G-code file leaves on the design's grid.

    Attributes
    ----------
    height_mm : (ny, nx) float64, mm
        Simulated top surface H, NaN where uncovered.
    error_mm : (ny, nx) float64, mm
        H - S on the part, NaN where uncovered or outside the part.
    owner : (ny, nx) int64
        Move index (into the G-code's moves) that forms H at each node, -1 where uncovered.
    interior : (ny, nx) bool
        The interior region of the metrics.
    report : dict
        JSON-ready metrics and counts (keys in :func:`simulate`).
    collision : CollisionResult
        Per-move penetration and per-bead over-fill (:mod:`nozzlepath.sim.collision`).
    """

    height_mm: np.ndarray
    error_mm: np.ndarray
    owner: np.ndarray
    interior: np.ndarray
    report: dict
    collision: object = None


def simulate(moves: Moves, zmap: ZMap, params: SimulationParams | None = None, *, nozzle=None, collision=None,
             progress: bool = False):
    """Simulate the print of ``moves`` over the design ``zmap``; the surface it leaves, its error, its collisions.

    Report keys: ``moves`` (``total``, ``extruding``, ``retractions``, ``extruded_length_mm``,
    ``top_surface`` and ``top_surface_length_mm``: the moves forming H on the part and their 3-D length,
    ``outside_grid``: extruding moves that touch no grid node), ``bead`` (``width_mm`` and ``height_mm``
    medians, ``height_p5_mm``, ``height_p95_mm``, ``width_source``, ``height_source``, ``overfull_moves``,
    ``filament_mm`` laid, ``unplaced_filament_mm``: filament fed on moves without horizontal motion),
    ``part`` and ``interior`` (:func:`error_metrics`), ``interior_margin_mm``, ``scallop_window_nodes``,
    ``grid`` (``shape``, ``spacing_mm``), ``params``, and ``collisions``: every move checked against the
    material laid before it, and the over-extrusion of every bead (:func:`nozzlepath.sim.collision.check_collisions`).

    Parameters
    ----------
    moves : Moves
        From :func:`nozzlepath.gcode.read.read_gcode`.
    zmap : ZMap
        The design surface S; H is computed on its grid.
    params : SimulationParams, optional
    nozzle : Nozzle, optional
        The nozzle whose envelope the collision check uses and whose tip face squeezes the fresh beads (default:
        ``Nozzle()``, a point tip).
    collision : CollisionParams, optional
        Tolerance, travel clearance and over-fill share of the check.
    progress : bool
        tqdm bar on stderr for large files.

    Raises
    ------
    GCodeError
        If no move lays a bead.
    """
    params = params or SimulationParams()
    if not moves.extruding.any():
        raise GCodeError(f"{moves.source}: no move lays a bead (no E increase along an X/Y move): nothing to simulate")
    beads = beads_from_moves(moves, params)
    nozzle = nozzle or Nozzle()
    face = fresh_windows(beads.move, beads.start_mm, beads.end_mm, len(moves), nozzle.tip_diameter_mm)
    height, bead_owner, touched = rasterise(beads, zmap, face=face, progress=progress)
    owner = np.where(bead_owner >= 0, beads.move[np.maximum(bead_owner, 0)], -1)
    mask = zmap.mask
    error = np.where(mask, height - zmap.z, np.nan)
    interior = interior_mask(mask, zmap.spacing_mm, params.interior_margin_mm)
    width = float(np.median(beads.width_mm)) if beads.width_mm.size else (params.bead_width_mm or DEFAULT_BEAD_WIDTH_MM)
    window = 2 * int(round(min(width / zmap.spacing_mm, max(zmap.shape)))) + 1  # beyond the grid: the grid
    visible = np.unique(owner[mask & (owner >= 0)])
    ext = moves.extruding
    laid = moves.deposit_mm
    report = {
        "moves": {
            "total": len(moves),
            "extruding": int(ext.sum()),
            "retractions": moves.retractions,
            "extruded_length_mm": float(moves.length_3d_mm[ext].sum()),
            "top_surface": int(visible.size),
            "top_surface_length_mm": float(moves.length_3d_mm[visible].sum()),
            "outside_grid": int(np.count_nonzero(~touched)),
        },
        "bead": {
            "width_mm": width,
            "height_mm": float(np.median(beads.height_mm)) if beads.height_mm.size else None,
            "height_p5_mm": float(np.percentile(beads.height_mm, 5)) if beads.height_mm.size else None,
            "height_p95_mm": float(np.percentile(beads.height_mm, 95)) if beads.height_mm.size else None,
            "width_source": beads.width_source,
            "height_source": beads.height_source,
            "overfull_moves": int(beads.overfull.sum()),
            "filament_mm": float(laid[ext].sum()),
            "unplaced_filament_mm": float(laid[~ext].sum()),
        },
        "part": error_metrics(error, mask, zmap.spacing_mm, window),
        "interior": error_metrics(error, interior, zmap.spacing_mm, window),
        "interior_margin_mm": params.interior_margin_mm,
        "scallop_window_nodes": window,
        "grid": {"shape": list(zmap.shape), "spacing_mm": zmap.spacing_mm},
        "params": {
            "offset_mm": list(params.offset_mm),
            "z_offset_mm": params.z_offset_mm,
            "bead_width_mm": params.bead_width_mm,
            "bead_height_mm": params.bead_height_mm,
            "filament_diameter_mm": params.filament_diameter_mm,
        },
    }
    checked = check_collisions(moves, beads, zmap.shape, zmap.spacing_mm, shift_mm(params), nozzle,
                               collision, mask=mask, owner=owner, progress=progress)
    report["collisions"] = checked.report
    return SimulationResult(height, error, owner, interior, report, checked)
