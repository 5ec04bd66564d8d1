"""The slicer's parameter records (layer heights and skin, the planar layers' fill, the whole slice), in a module
without kernels or geometry libraries: the ``slice`` parser reads their defaults without loading numba, shapely or
scikit-image. :mod:`nozzlepath.paths.part.body` and :mod:`nozzlepath.paths.part.slice` import them from here (the
names stay importable there too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...checks import number
from ...errors import ParameterError
from ...limits import ANGLE_DEG, CLEARANCE_MM, HEIGHT_MM, STEP_MM, TOLERANCE_MM, WIDTH_MM
from ..toolpath import QUALITY

INFILL_PATTERNS = ("rectilinear", "grid")


@dataclass(frozen=True)
class Staircase:
    """Heights of the planar layers and the skin above them (mm).

    Parameters
    ----------
    first_layer_mm, layer_mm : float
        First layer's height and every later layer's (> 0).
    skin_layers : int
        Number N of conformal shells (>= 1); their total thickness is ``skin_layers * skin_mm``.
    skin_mm : float
        Shell thickness h_skin (> 0); shell j (1 = lowest) lies on S - (N - j) * h_skin.
    min_bead_mm, max_bead_mm : float
        Bead height range of the shells: min <= skin_mm <= max (so the layers nest).
    """

    first_layer_mm: float = 0.2
    layer_mm: float = 0.2
    skin_layers: int = 3
    skin_mm: float = 0.1
    min_bead_mm: float = 0.05
    max_bead_mm: float = 0.3

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        s("first_layer_mm", HEIGHT_MM.check("first_layer_height_mm", self.first_layer_mm))
        s("layer_mm", HEIGHT_MM.check("layer_height_mm", self.layer_mm))
        s("skin_layers", number("skin_layers", self.skin_layers, low=1, high=50, integer=True))
        s("skin_mm", HEIGHT_MM.check("skin_height_mm", self.skin_mm))
        s("min_bead_mm", HEIGHT_MM.check("min_bead_height_mm", self.min_bead_mm))
        s("max_bead_mm", HEIGHT_MM.check("max_bead_height_mm", self.max_bead_mm))
        for bound, name, holds in (("min", "at least", self.min_bead_mm <= self.skin_mm),
                                   ("max", "at most", self.skin_mm <= self.max_bead_mm)):
            if not holds:
                raise ParameterError(f"skin_height_mm and {bound}_bead_height_mm: the shell thickness must be {name} "
                                     f"the {bound}imum bead height, got {self.skin_mm:g} and "
                                     f"{getattr(self, f'{bound}_bead_mm'):g} (min <= skin <= max)")

    @property
    def skin_total_mm(self) -> float:
        """T_skin: the shells' total thickness, mm."""
        return self.skin_layers * self.skin_mm

    def shell_offset_mm(self, shell: int) -> float:
        """How far shell ``shell`` (1..N) lies below S, mm."""
        return (self.skin_layers - shell) * self.skin_mm

    def tops_mm(self, z_max_mm: float) -> np.ndarray:
        """Layer tops z_0 < z_1 < ... up to ``z_max_mm`` (mm), each rounded to 1e-9 mm."""
        if z_max_mm < self.first_layer_mm:
            return np.zeros(0)
        n = int(math.floor((z_max_mm - self.first_layer_mm) / self.layer_mm + 1e-9)) + 1
        return np.round(self.first_layer_mm + self.layer_mm * np.arange(n), 9)

    def layer_field(self, s_mm, tops_mm: np.ndarray, k: int, planar=None):
        """Field >= 0 where layer k is printed, for design heights ``s_mm`` (continuous in S, mm).

        ``planar`` (bool, the shape of ``s_mm``): where the top is printed in planar layers instead of shells,
        layer k is printed where S >= z_k - h_k / 2 (h_k its height: the nearest layer top to S, as planar
        slicers round), field S - z_k + h_k / 2.
        """
        s = np.asarray(s_mm, dtype=float)
        z, z_prev = tops_mm[k], (tops_mm[k - 1] if k > 0 else 0.0)
        s1 = s - self.shell_offset_mm(1)
        extra = np.minimum(s1 - self.min_bead_mm - z, s1 - self.max_bead_mm - z_prev)
        shelled = np.maximum(s - self.skin_total_mm - z, extra)
        return shelled if planar is None else np.where(planar, s - (z - 0.5 * (z - z_prev)), shelled)

    def layer_count(self, s_mm, tops_mm: np.ndarray, planar=None):
        """Number of planar layers printed under design heights ``s_mm`` (int64, same shape; 0 where NaN).

        Both conditions of the module docstring hold for a prefix of the layers, so the count is the
        longer prefix: layers with z_k <= S - T_skin, and layers with z_k <= S_1 - min bead whose
        layer below (the bed for k = 0) has z_{k-1} <= S_1 - max bead. Where ``planar``: the layers with
        z_k - h_k / 2 <= S (:meth:`layer_field`).
        """
        s = np.asarray(s_mm, dtype=float)
        ok = np.isfinite(s)
        s = np.where(ok, s, -np.inf)
        s1 = s - self.shell_offset_mm(1)
        n_a = np.searchsorted(tops_mm, s - self.skin_total_mm, side="right")
        c1 = np.searchsorted(tops_mm, s1 - self.min_bead_mm, side="right")
        c2 = np.searchsorted(tops_mm, s1 - self.max_bead_mm, side="right")
        n_b = np.where(s1 - self.max_bead_mm >= 0, np.minimum(c1, c2 + 1), 0)
        count = np.maximum(n_a, n_b)
        if planar is not None:
            mid = tops_mm - 0.5 * np.diff(tops_mm, prepend=0.0)
            count = np.where(planar, np.searchsorted(mid, s, side="right"), count)
        return np.where(ok, count, 0).astype(np.int64)

    def floor_mm(self, s_mm, tops_mm: np.ndarray, planar=None):
        """Top of the planar body under design heights ``s_mm`` (0: the bed), mm; same shape as ``s_mm``.
        ``planar`` as for :meth:`layer_count`."""
        count = self.layer_count(s_mm, tops_mm, planar)
        if not len(tops_mm):  # a part lower than the first layer: the bed
            return np.zeros(count.shape)
        return np.where(count > 0, tops_mm[np.maximum(count - 1, 0)], 0.0)

    def shell_height_mm(self, s_mm, tops_mm: np.ndarray, shell: int):
        """Bead height and kind of floor of shell ``shell`` over design heights ``s_mm`` (arrays of its shape).

        Under the shell lies the planar body (or the bed) or the shells from the lowest printed one
        up. The height is the shell's surface minus that floor (mm); a lower shell thinner than
        ``min_bead_mm`` is left to the shell above, which then fills from the same floor; a height
        below ``min_bead_mm`` means the shell is not printed there. The kind (int64) is
        64 x the number of planar layers below + the lowest shell printed below (0: none): it
        changes exactly where the floor steps.
        """
        s = np.asarray(s_mm, dtype=float)
        count = self.layer_count(s, tops_mm)
        floor = np.where(count > 0, tops_mm[np.maximum(count - 1, 0)], 0.0)
        first = np.zeros(s.shape, dtype=np.int64)
        for j in range(1, shell + 1):
            t = s - self.shell_offset_mm(j) - floor
            if j < shell:
                printed = t >= self.min_bead_mm
                floor = np.where(printed, floor + t, floor)
                first = np.where(printed & (first == 0), j, first)
        return t, 64 * count + first


@dataclass(frozen=True)
class LayerPlan:
    """How a planar layer is filled (mm, percent, degrees)."""

    width_mm: float = 0.45
    perimeters: int = 2
    infill_density_pct: float = 15.0
    infill_pattern: str = "rectilinear"
    bottom_layers: int = 3
    support_layers: int = 2

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        s("width_mm", WIDTH_MM.check("width_mm", self.width_mm))
        s("perimeters", number("perimeters", self.perimeters, low=0, high=50, integer=True))
        s("infill_density_pct", number("infill_density_pct", self.infill_density_pct, low=0.0, high=100.0))
        if self.infill_pattern not in INFILL_PATTERNS:
            raise ParameterError(f"infill_pattern must be one of {INFILL_PATTERNS}, got {self.infill_pattern!r}")
        s("bottom_layers", number("bottom_layers", self.bottom_layers, low=0, high=10_000, integer=True))
        s("support_layers", number("support_layers", self.support_layers, low=0, high=10_000, integer=True))


#: ``--quality`` -> top interior RMS target (mm) of the whole-part tuner (``optim.part_tune``): ``normal`` is a third of
#: PrusaSlicer 0.05 mm layers' on the shipped dome, wave and saddle (0.0138-0.0144 mm,
#: experiments/results/compare_whole_part.md), ``fine`` about half of that.
QUALITY_RMS_MM = {"draft": 0.010, "normal": 0.0045, "fine": 0.0025}

#: Patterns of the top shell: the planner's XY-parallel raster, or fall-line paths
#: (:mod:`nozzlepath.paths.top.fall_line`).
TOP_PATTERNS = ("fall-line", "raster")


@dataclass(frozen=True)
class SliceParams:
    """Everything :func:`slice_part` needs besides the surface and the nozzle (mm, degrees, percent).

    Parameters
    ----------
    stair : Staircase
        Layer heights and the skin (shells, their thickness and bead range).
    layers : LayerPlan
        Width, perimeters, infill and solid layers of the planar body (and the shells' width and perimeters).
    lambda_max_mm, tol_mm : float
        The shells' planner: largest step between NL-points and the chord / line-check tolerance (> 0).
    reach_tol_mm : float or None
        Largest tip-to-design gap the printability check accepts (> 0); None: ``tol_mm``.
    skin_angle_deg : float
        Raster direction of the top shell; the shells below alternate by 90 degrees.
    top_pattern : str
        Pattern of the top shell (:data:`TOP_PATTERNS`); default fall-line, the smoother top (README, slice).
    top_tol_mm : float
        Chord and line-check tolerance of the fall-line top shell (> 0); default the quality preset's
        (:data:`nozzlepath.paths.top.fall_line.QUALITY`). The raster top and the inner shells use ``tol_mm``.
    allow_unprintable : bool
        Print the shells over the whole top on their NL-surfaces, even where the head cannot leave the design
        (default: planar top layers there, :mod:`nozzlepath.paths.part.regions`).
    require_conformal : bool
        Refuse (``UnprintableError``) a top the head cannot print conformally everywhere, instead of printing
        planar top layers where it cannot.
    z_hop_mm : float
        Travel height (> 0) above everything printed along a travel.
    top_gap_mm : float or None
        Largest gap between the fall-line top shell's neighbouring paths (> 0, at most the bead width; the smallest
        is half of it); None: w - h of the skin bead, where the neighbours' flat tops just overlap.
    """

    stair: Staircase = field(default_factory=Staircase)
    layers: LayerPlan = field(default_factory=LayerPlan)
    lambda_max_mm: float = 2.0
    tol_mm: float = 0.01
    reach_tol_mm: float | None = None
    skin_angle_deg: float = 0.0
    top_pattern: str = "fall-line"
    top_tol_mm: float = QUALITY["tol_mm"]
    allow_unprintable: bool = False
    require_conformal: bool = False
    z_hop_mm: float = 0.4
    top_gap_mm: float | None = None

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        if not isinstance(self.stair, Staircase) or not isinstance(self.layers, LayerPlan):
            raise ParameterError("stair must be a Staircase and layers a LayerPlan")
        s("lambda_max_mm", STEP_MM.check("lambda_max_mm", self.lambda_max_mm))
        s("tol_mm", TOLERANCE_MM.check("tol_mm", self.tol_mm))
        if self.reach_tol_mm is not None:
            s("reach_tol_mm", TOLERANCE_MM.check("reach_tol_mm", self.reach_tol_mm))
        s("skin_angle_deg", ANGLE_DEG.check("skin_angle_deg", self.skin_angle_deg))
        s("top_tol_mm", TOLERANCE_MM.check("top_tol_mm", self.top_tol_mm))
        if self.top_pattern not in TOP_PATTERNS:
            raise ParameterError(f"top_pattern must be one of {TOP_PATTERNS}, got {self.top_pattern!r}")
        for name in ("allow_unprintable", "require_conformal"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.allow_unprintable and self.require_conformal:
            raise ParameterError("allow_unprintable and require_conformal: give one or the other (shells everywhere "
                                 "anyway, or a refusal where the head cannot print them)")
        s("z_hop_mm", CLEARANCE_MM.check("z_hop_mm", self.z_hop_mm))
        if not self.z_hop_mm > 0:
            raise ParameterError("z_hop_mm must be > 0, got 0")
        if self.top_gap_mm is not None:
            s("top_gap_mm", number("top_gap_mm", self.top_gap_mm, low=0.0, low_open=True, high=self.layers.width_mm))
        if self.layers.width_mm < self.stair.max_bead_mm:
            raise ParameterError(f"max_bead_height_mm and width_mm: the thickest bead ({self.stair.max_bead_mm:g}) "
                                 f"must not exceed the bead width ({self.layers.width_mm:g}): a bead cannot be taller "
                                 "than wide")
        if self.layers.width_mm < max(self.stair.first_layer_mm, self.stair.layer_mm):
            raise ParameterError("layer heights and width_mm: layer heights must not exceed the bead width "
                                 f"({self.layers.width_mm:g}), got {self.stair.first_layer_mm:g} and "
                                 f"{self.stair.layer_mm:g}")

    def shell_angle_deg(self, shell: int) -> float:
        """Raster direction of shell ``shell`` (1..N): the top's, turned 90 degrees on every shell below."""
        return self.skin_angle_deg + 90.0 * ((self.stair.skin_layers - shell) % 2)
