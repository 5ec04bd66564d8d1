"""Meshes -> Z-maps: the exact top envelope against brute-force references, placement, the shipped test meshes."""

import os
import warnings

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from mesh_reference import brute_envelope, ray_envelope

from nozzlepath import SurfaceError, ZMap, load_surface
from nozzlepath.errors import SurfaceWarning
from nozzlepath.surface.mesh import MeshParams, Placement, mesh_zmap, open_edge_count, read_mesh, top_envelope
from nozzlepath.surface.stl import write_zmap_stl, zmap_solid_triangles

DATA = os.path.join(os.path.dirname(__file__), "..", "data", "meshes")


def data(name):
    return os.path.join(DATA, name)


def nodes(tri, h):
    """The grid's node coordinates as the docs define them: x_min + j*h, the last one no further than x_max."""
    lo, hi = tri[..., :2].reshape(-1, 2).min(axis=0), tri[..., :2].reshape(-1, 2).max(axis=0)
    n = np.floor((hi - lo) / h + 1e-3).astype(int) + 1
    xs, ys = lo[0] + h * np.arange(n[0]), lo[1] + h * np.arange(n[1])
    return np.minimum(xs, hi[0]), np.minimum(ys, hi[1])


def envelope(tri, h):
    return mesh_zmap(tri, MeshParams(spacing_mm=h, keep_z=True)).z


def bumpy_sphere(seed, subdivisions=2):
    """A closed, star-shaped, non-convex mesh with overhangs: an icosphere with random radii, randomly placed."""
    rng = np.random.default_rng(seed)
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    v = m.vertices * rng.uniform(0.6, 1.4, (len(m.vertices), 1)) * rng.uniform(1.5, 3.0)
    v = v + rng.uniform(-5, 5, 3)
    return v[m.faces]


def hull(seed, n=30):
    rng = np.random.default_rng(seed)
    m = trimesh.convex.convex_hull(rng.normal(size=(n, 3)) * rng.uniform(1, 3, 3) + rng.uniform(-3, 3, 3))
    return m.vertices[m.faces]


def assert_same(a, b, tol=1e-9):
    assert a.shape == b.shape
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    assert np.nanmax(np.abs(a - b)) <= tol


@pytest.mark.parametrize("seed", range(4))
def test_random_closed_meshes_equal_brute_force(seed):
    tri = bumpy_sphere(seed, subdivisions=1)
    h = [0.17, 0.25, 0.31, 0.4][seed]
    assert_same(envelope(tri, h), brute_envelope(tri, *nodes(tri, h)))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10**6), h=st.sampled_from([0.125, 0.2, 0.37]))
def test_random_hulls_equal_brute_force(seed, h):
    tri = hull(seed, n=12)
    assert_same(envelope(tri, h), brute_envelope(tri, *nodes(tri, h)))


@pytest.mark.parametrize("seed", range(3))
def test_random_closed_meshes_equal_trimesh_rays(seed):
    tri = bumpy_sphere(100 + seed, subdivisions=3)
    h = 0.07
    assert_same(envelope(tri, h), ray_envelope(tri, *nodes(tri, h)))
    tri = hull(200 + seed, n=200)
    assert_same(envelope(tri, h), ray_envelope(tri, *nodes(tri, h)))


@pytest.mark.parametrize("name", ["step.stl", "pyramid_ascii.stl", "mushroom.obj", "frame.ply", "sheet_open.off"])
@pytest.mark.parametrize("h", [0.25, 0.5])
def test_grid_aligned_meshes_equal_brute_force(name, h):
    """Vertices on nodes, edges along grid lines and diagonals through nodes, vertical walls on grid lines."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SurfaceWarning)  # the open sheet
        tri = read_mesh(data(name))
    assert_same(envelope(tri, h), brute_envelope(tri, *nodes(tri, h)))


def test_pyramid_analytic_and_formats_agree(tmp_path):
    z = load_surface(data("pyramid_ascii.stl"), spacing_mm=0.25)
    x, y = np.meshgrid(z.x_mm, z.y_mm)
    expect = 3.0 * (1 - np.maximum(abs(x - 2), abs(y - 2)) / 2)
    assert z.shape == (17, 17) and z.origin_mm == (0.0, 0.0)
    assert_same(z.z, expect)
    assert z.z[8, 8] == 3.0  # the apex sits on node (8, 8)
    tri = read_mesh(data("pyramid_ascii.stl"))
    m = trimesh.Trimesh(tri.reshape(-1, 3), np.arange(3 * len(tri)).reshape(-1, 3))
    for ext in ("stl", "obj", "ply", "off", "3mf"):
        path = tmp_path / f"p.{ext}"
        m.export(path)
        assert_same(load_surface(path, spacing_mm=0.25).z, expect)


def test_vertical_step_wall_gives_its_top():
    """Nodes on the wall x = 2 between the 2 mm and the 1 mm block take the top of the wall, 2 mm."""
    z = load_surface(data("step.stl"), spacing_mm=0.5)
    x = z.x_mm
    assert np.all(z.z[:, x <= 2] == 2.0) and np.all(z.z[:, x > 2] == 1.0)


def test_lone_vertical_triangle_contributes_its_top_edge():
    tri = np.array([[[0.0, 1.0, 0.0], [2.0, 1.0, 0.0], [2.0, 1.0, 3.0]]])
    xs, ys = np.arange(0, 2.01, 0.5), np.array([0.5, 1.0, 1.5])
    z = top_envelope(tri, xs, ys, 0.5)
    np.testing.assert_array_equal(z[1], 1.5 * xs)
    assert np.isnan(z[0]).all() and np.isnan(z[2]).all()
    # a wall whose corner stands exactly on a node: the vertical edge gives its top
    tri = np.array([[[1.0, 1.0, 0.0], [1.0, 1.0, 2.0], [1.0, 1.0, 1.0]]])
    z = top_envelope(tri, xs, ys, 0.5)
    assert z[1, 2] == 2.0 and np.isfinite(z).sum() == 1
    assert_same(top_envelope(tri, xs, ys, 0.5), brute_envelope(tri, xs, ys))


def test_overhang_is_ignored_top_is_the_cap():
    z = load_surface(data("mushroom.obj"), spacing_mm=0.25)
    assert z.shape == (17, 17) and np.all(z.z == 2.75)


def test_hole_in_the_top_is_nan():
    z = load_surface(data("frame.ply"), spacing_mm=0.25)
    x, y = np.meshgrid(z.x_mm, z.y_mm)
    inside = (x > 1.5) & (x < 2.5) & (y > 1) & (y < 2.5)
    assert inside.sum() == 3 * 5
    assert np.isnan(z.z[inside]).all() and np.all(z.z[~inside] == 1.0)  # the hole's rim (closed) is material


def test_open_mesh_warns_and_gives_the_sheet():
    with pytest.warns(SurfaceWarning, match="8 open edges"):
        z = load_surface(data("sheet_open.off"), spacing_mm=0.5, keep_z=True)
    assert_same(z.z, np.broadcast_to(1 + z.x_mm / 4, z.shape))


def test_closed_meshes_have_no_open_edges():
    for name in ("step.stl", "pyramid_ascii.stl", "mushroom.obj", "frame.ply", "box_inch.3mf"):
        assert open_edge_count(read_mesh(data(name))) == 0


def test_3mf_units_honoured_and_overridden():
    z = load_surface(data("box_inch.3mf"), spacing_mm=0.1, keep_z=True)
    assert z.extent_mm[1] == pytest.approx(25.4) and z.extent_mm[3] == pytest.approx(12.7)
    assert np.allclose(z.z, 6.35)
    z = load_surface(data("box_inch.3mf"), spacing_mm=0.01, units="mm", keep_z=True)
    assert z.shape == (51, 101) and np.allclose(z.z, 0.25)


@pytest.mark.parametrize("origin", [(0.5, -1.25), (0.0, 0.0)])
def test_round_trip_with_the_stl_writer(tmp_path, origin):
    """Z-map -> nozzlepath STL solid -> Z-map: the same heights (float32-exact heights and nodes)."""
    rng = np.random.default_rng(5)
    z = np.round(rng.uniform(2, 6, (13, 17)) * 64) / 64
    z[4:7, 5:9] = np.nan  # a hole: its rim nodes are corners of full cells, so they survive
    zm = ZMap(z, 0.25, origin)
    bottom = write_zmap_stl(tmp_path / "s.stl", zm, base_mm=1.0)
    back = load_surface(tmp_path / "s.stl", spacing_mm=0.25)
    assert back.shape == zm.shape and back.origin_mm == origin and back.spacing_mm == 0.25
    assert_same(back.z, z - bottom, tol=0.0)
    keep = load_surface(tmp_path / "s.stl", spacing_mm=0.25, keep_z=True)
    assert_same(keep.z, z, tol=0.0)
    assert_same(mesh_zmap(zmap_solid_triangles(zm, bottom), MeshParams(0.25, keep_z=True)).z, z, tol=0.0)


def test_round_trip_float32_at_0_1_mm(tmp_path, shared):
    """At 0.1 mm the STL's float32 vertices are off the float64 nodes by ~1e-8 mm: heights within float32 rounding."""
    zm = ZMap(shared("dome")[::4, ::4], 0.1, (3.7, -1.3))
    write_zmap_stl(tmp_path / "d.stl", zm, base_mm=1.0)
    back = load_surface(tmp_path / "d.stl", spacing_mm=0.1, keep_z=True)
    assert back.shape == zm.shape and np.allclose(back.origin_mm, zm.origin_mm, atol=1e-6)
    assert np.isfinite(back.z).all()  # the edge nodes too, though the float32 edges miss them by ~1e-7 mm
    assert np.max(np.abs(back.z - zm.z)) < 1e-5


def test_placement_origin_center_keep_z():
    tri = bumpy_sphere(7)
    zmin = tri[..., 2].min()
    lo = tri[..., :2].reshape(-1, 2).min(axis=0)
    hi = tri[..., :2].reshape(-1, 2).max(axis=0)
    base = mesh_zmap(tri, MeshParams(0.2))
    assert base.origin_mm == (lo[0], lo[1]) and np.nanmin(base.z) >= 0
    assert_same(base.z, mesh_zmap(tri, MeshParams(0.2, keep_z=True)).z - zmin)
    moved = mesh_zmap(tri, MeshParams(0.2), Placement(origin_mm=(100, 50)))
    assert moved.origin_mm == (100.0, 50.0) and np.array_equal(moved.z, base.z, equal_nan=True)
    c = mesh_zmap(tri, MeshParams(0.2), Placement(center=True))
    assert c.origin_mm == pytest.approx(tuple(-(hi - lo) / 2))


def test_rotation_about_x_turns_z_into_y():
    tri = read_mesh(data("box_inch.3mf"))  # 25.4 x 12.7 x 6.35 mm
    z = mesh_zmap(tri, MeshParams(0.1, rotate_x_deg=90))
    assert z.extent_mm[3] - z.extent_mm[2] == pytest.approx(6.3, abs=0.1)
    assert np.nanmax(z.z) == pytest.approx(12.7)
    z = mesh_zmap(tri, MeshParams(0.1, rotate_y_deg=-90))
    assert np.nanmax(z.z) == pytest.approx(25.4) and z.extent_mm[1] - z.extent_mm[0] == pytest.approx(6.3, abs=0.1)


def test_no_area_names_a_spacing_that_works():
    tri = read_mesh(data("box_inch.3mf"), units="mm")  # 1 x 0.5 x 0.25 mm
    with pytest.raises(SurfaceError, match=r"no area at spacing 0.6 mm .* a spacing of 0.30 mm would work") as e:
        mesh_zmap(tri, MeshParams(0.6))
    assert "--units inch" in str(e.value)
    assert mesh_zmap(tri, MeshParams(0.3)).shape == (2, 4)


GALLERY = "/usr/share/PrusaSlicer/shapes"


@pytest.mark.skipif(not os.path.isdir(GALLERY), reason=f"PrusaSlicer's shape gallery ({GALLERY}) is not installed")
@pytest.mark.parametrize("name", ["bunny.stl", "sphere.stl", "cone.stl", "pyramid.stl", "torus.stl"])
def test_prusaslicer_gallery_against_rays(name):
    tri = read_mesh(os.path.join(GALLERY, name))
    h = 0.37  # off every round number, so nodes fall generically on the scans' edges
    assert_same(envelope(tri, h), ray_envelope(tri, *nodes(tri, h)))


HEADS = {"stl": [b"solid x\n", b" " * 80 + b"\x02\x00\x00\x00"], "obj": [b"v 0 0 0\nv 1 0 0\nf 1 2 ", b""],
         "ply": [b"ply\nformat ascii 1.0\nelement vertex 3\n", b"ply\n"], "off": [b"OFF\n3 1 0\n", b"OFF\n"],
         "3mf": [b"PK\x03\x04", b"PK\x03\x04\x14\x00"]}


@settings(max_examples=60, deadline=None)
@given(kind=st.sampled_from(sorted(HEADS)), which=st.integers(0, 1), tail=st.binary(max_size=300))
def test_garbage_is_a_surface_error_never_a_crash(tmp_path_factory, kind, which, tail):
    path = tmp_path_factory.mktemp("junk") / f"junk.{kind}"
    path.write_bytes(HEADS[kind][which] + tail)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SurfaceWarning)
        try:
            z = load_surface(path, spacing_mm=0.5)
        except SurfaceError:
            return
    assert isinstance(z, ZMap)


@settings(max_examples=30, deadline=None)
@given(n=st.integers(0, 40), seed=st.integers(0, 2**31), extra=st.sampled_from([b"", b"x", b"\0" * 49]))
def test_a_binary_stl_is_read_as_trimesh_reads_it(n, seed, extra):
    import io

    from nozzlepath.surface.stl import is_binary_stl, read_binary_stl, stl_bytes

    tri = np.random.default_rng(seed).normal(size=(n, 3, 3)) * 100
    data = stl_bytes(tri) + extra
    assert is_binary_stl(data) == (extra == b"")
    if extra:  # not a binary STL by its length: trimesh would read it as ASCII
        return
    want = trimesh.exchange.stl.load_stl(io.BytesIO(data))
    vertices, faces = read_binary_stl(data)
    if n == 0:
        assert "vertices" not in want and vertices.shape == (0, 3) and faces.shape == (0, 3)
        return
    assert vertices.dtype == want["vertices"].dtype and vertices.tobytes() == want["vertices"].tobytes()
    assert np.array_equal(faces, want["faces"]) and faces.dtype == np.int64


def test_a_binary_stl_loads_without_trimesh(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "dome.stl"
    write_zmap_stl(path, ZMap(np.fromfunction(lambda i, j: 2.0 - 0.01 * ((i - 5) ** 2 + (j - 5) ** 2), (11, 11)), 1.0),
                   base_mm=1.0)
    code = ("import sys; from nozzlepath import load_surface; z = load_surface(sys.argv[1], spacing_mm=0.5); "
            "print(z.shape, 'trimesh' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, check=True)
    assert out.stdout.split()[-1] == "False", out.stdout
