"""Hybrid tops: where the top is conformal and where planar (paths.part.regions), and the planar layers' rounding."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from nozzlepath import Nozzle, ZMap, nl_surface
from nozzlepath.cspace.reach import face_footprint, reach_gap
from nozzlepath.paths.part.regions import SMALL, top_regions
from nozzlepath.paths.part.slice_params import Staircase

W = 0.45


def _grid(n, h=0.1):
    y, x = np.mgrid[0:n, 0:n] * h
    return x, y


def test_flat_plate_is_all_conformal_with_any_head():
    z = np.full((41, 41), 2.0)
    head = Nozzle(tip_diameter_mm=1.0, half_angle_deg=45, block_size_mm=(16, 20), block_height_mm=4.5)
    reg = top_regions(nl_surface(ZMap(z, 0.1), head), 0.01, W)
    assert reg.conformal.all() and not reg.hybrid and (reg.planar_part == -1).all()
    assert reg.to_dict() == {"conformal_share": 1.0, "planar_area_mm2": 0.0, "planar_by_part_mm2": {},
                             "min_region_mm": 3 * W}


def test_a_wall_beside_a_shallow_top_makes_the_foot_planar_and_names_the_block():
    x, y = _grid(121)
    z = np.where(x < 4.0, 1.0 + 0.05 * x, 9.0)  # a shallow ramp at the foot of a 8 mm wall
    head = Nozzle(tip_diameter_mm=0.8, half_angle_deg=45, block_size_mm=(6, 6), block_height_mm=3.0)
    nls = nl_surface(ZMap(z, 0.1), head)
    reg = top_regions(nls, 0.01, W)
    assert reg.hybrid
    ramp = x < 4.0
    # The block (3 mm wide each side of the tip) cannot come within ~3 mm of the wall's foot: that strip is planar.
    assert reg.planar[(x > 3.2) & (x < 3.9)].all()
    assert reg.conformal[(x < 0.5) & (np.abs(y - 6) < 4)].all()  # far from the wall: conformal
    assert reg.conformal[~ramp].all()  # the wall's top is reached
    names = {reg.names[k] for k in np.unique(reg.planar_part[reg.planar]).tolist()}
    assert "block" in names
    # Every planar node the head could not leave is labelled; the rest of the planar nodes are small regions.
    bad = np.nan_to_num(reach_gap(nls)) > 0.01
    assert (reg.planar_part[reg.planar & ~bad] == reg.names.index(SMALL)).all()
    assert (reg.planar_part[~reg.planar] == -1).all()


def test_a_speck_joins_the_shells_and_a_sliver_joins_the_planar_top():
    z = np.zeros((81, 81))
    z[40, 40] = -0.05  # a dimple under a flat face: one unreachable node
    reg = top_regions(nl_surface(ZMap(z, 0.1), Nozzle(tip_diameter_mm=0.4)), 0.01, W)
    assert not reg.hybrid
    # A conformal strip 2 bead widths wide between two unreachable slots wider than the face: planar.
    x, y = _grid(81)
    z = np.where((np.abs(x - 3.55) < 0.35) | (np.abs(x - 4.55) < 0.35), 0.0, 1.0)
    nls = nl_surface(ZMap(z, 0.1), Nozzle(tip_diameter_mm=0.8, half_angle_deg=10, cone_height_mm=0.5))
    reg = top_regions(nls, 0.01, W)
    assert reg.planar[20:60, 40:42].all()  # the ridge between them, 0.3 mm: no shell there
    # No conformal region narrower than the smallest kept: an opening by its disc leaves the conformal set as is.
    k = face_footprint(0.5 * reg.min_region_mm, 0.1)
    r = k.shape[0]
    opened = ndimage.binary_opening(np.pad(reg.conformal, r + 1, constant_values=True), structure=k)
    assert np.array_equal(opened[r + 1:-r - 1, r + 1:-r - 1], reg.conformal)


@settings(max_examples=200, deadline=None)
@given(s=st.floats(0.0, 30.0), layer=st.sampled_from([0.1, 0.15, 0.2, 0.3]), first=st.sampled_from([0.2, 0.3]))
def test_planar_layers_round_to_the_nearest_top(s, layer, first):
    stair = Staircase(first_layer_mm=first, layer_mm=layer)
    tops = stair.tops_mm(s + 0.5 * max(layer, first))
    planar = np.array([True])
    floor = float(stair.floor_mm(np.array([s]), tops, planar)[0])
    count = int(stair.layer_count(np.array([s]), tops, planar)[0])
    if s < first / 2:
        assert count == 0 and floor == 0.0
    else:  # S between the midpoints of the top layer and of the next: the nearest layer top
        h = first if count == 1 else layer
        assert floor - s <= 0.5 * h + 1e-9 and s - floor <= 0.5 * layer + 1e-9
    # The field agrees with the count: layer k printed iff k < count.
    for k in range(len(tops)):
        assert (stair.layer_field(np.array([s]), tops, k, planar)[0] >= 0) == (k < count)


def test_planar_mask_leaves_the_shelled_staircase_unchanged():
    stair = Staircase()
    s = np.linspace(0, 10, 101)
    tops = stair.tops_mm(10.1)
    off = np.zeros(s.shape, bool)
    assert np.array_equal(stair.layer_count(s, tops, off), stair.layer_count(s, tops))
    assert np.array_equal(stair.floor_mm(s, tops, off), stair.floor_mm(s, tops))
    for k in range(0, len(tops), 7):
        assert np.array_equal(stair.layer_field(s, tops, k, off), stair.layer_field(s, tops, k))


@pytest.mark.parametrize("bad", [dict(allow_unprintable=True, require_conformal=True), dict(require_conformal=1)])
def test_slice_params_refuse_contradictory_region_options(bad):
    from nozzlepath.errors import ParameterError
    from nozzlepath.paths.part.slice_params import SliceParams

    with pytest.raises(ParameterError):
        SliceParams(**bad)
