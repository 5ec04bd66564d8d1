"""Real meshes in: PrusaSlicer's shape gallery as Z-maps, timed, checked against trimesh's rays, and checked for print.

    python experiments/mesh_gallery.py [--spacing 0.1] [--out experiments/results]

For each of bunny (a real scan), sphere, torus, cone and pyramid from PrusaSlicer's gallery
(``/usr/share/PrusaSlicer/shapes``, Debian package ``prusa-slicer``): read it (trimesh, nozzlepath's checks),
take its top envelope at ``--spacing`` (the default placement: lowest point on the bed, XY as in the file),
compare the heights with trimesh's ray casting straight down at 5000 random nodes, and run the printability
check with the default nozzle (40 deg cone, 2 mm). Writes ``mesh_gallery.md`` (table, versions),
``mesh_gallery.csv`` and ``mesh_gallery.cmd`` under ``--out``. Without the gallery it says so and writes nothing.
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import platform
import shlex
import sys
import time
import warnings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from nozzlepath import Nozzle, nl_surface  # noqa: E402
from nozzlepath.cspace.printability import check_printability  # noqa: E402
from nozzlepath.errors import SurfaceWarning  # noqa: E402
from nozzlepath.surface.mesh import MeshParams, grid_nodes, mesh_zmap, open_edge_count, read_mesh  # noqa: E402

GALLERY = "/usr/share/PrusaSlicer/shapes"
SHAPES = ("bunny", "sphere", "torus", "cone", "pyramid")
N_RAYS = 5000


def ray_heights(tri, xs, ys, i, j):
    """trimesh's first hit straight down at nodes (xs[j], ys[i]); NaN where none."""
    import trimesh
    from trimesh.ray.ray_triangle import RayMeshIntersector

    mesh = trimesh.Trimesh(tri.reshape(-1, 3), np.arange(3 * len(tri)).reshape(-1, 3), process=False)
    origins = np.stack([xs[j], ys[i], np.full(i.size, tri[..., 2].max() + 1.0)], axis=1)
    loc, idx, _ = RayMeshIntersector(mesh).intersects_location(origins, np.tile([0.0, 0.0, -1.0], (i.size, 1)),
                                                               multiple_hits=False)
    out = np.full(i.size, np.nan)
    out[idx] = loc[:, 2]
    return out


def one(name, h):
    path = os.path.join(GALLERY, f"{name}.stl")
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SurfaceWarning)  # counted below
        tri = read_mesh(path)
    t_read = time.perf_counter() - t0
    t0 = time.perf_counter()
    zm = mesh_zmap(tri, MeshParams(h))
    t_raster = time.perf_counter() - t0
    lo, hi = tri.min(axis=(0, 1)), tri.max(axis=(0, 1))
    xs, ys = grid_nodes(lo[0], hi[0], h), grid_nodes(lo[1], hi[1], h)
    rng = np.random.default_rng(0)
    pick = rng.choice(zm.z.size, size=min(N_RAYS, zm.z.size), replace=False)
    i, j = np.divmod(pick, zm.shape[1])
    rays = ray_heights(tri, xs, ys, i, j) - lo[2]
    ours = zm.z[i, j]
    t0 = time.perf_counter()
    report = check_printability(nl_surface(zm, Nozzle()), 0.01)
    t_check = time.perf_counter() - t0
    size = hi - lo
    return {
        "shape": name, "triangles": len(tri), "open_edges": open_edge_count(tri),
        "size_mm": f"{size[0]:.1f} x {size[1]:.1f} x {size[2]:.1f}", "zmap": f"{zm.shape[1]} x {zm.shape[0]}",
        "material_pct": round(100 * float(zm.mask.mean()), 1), "read_s": round(t_read, 3),
        "rasterise_s": round(t_raster, 3),
        "rays_max_diff_mm": f"{float(np.nanmax(np.abs(ours - rays))):.1e}",
        "rays_nan_agree": bool(np.array_equal(np.isnan(ours), np.isnan(rays))),
        "printable": report.printable, "unreachable_pct": round(100 * report.unreachable_fraction, 2),
        "max_gap_mm": round(report.max_gap_mm, 3), "max_slope_deg": round(report.max_slope_deg, 1),
        "max_printable_half_angle_deg": (None if report.max_printable_half_angle_deg is None
                                         else round(report.max_printable_half_angle_deg, 1)),
        "no_cone_reason": report.no_cone_reason or "",
        "check_s": round(t_check, 2),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=0.1, help="grid spacing in mm (default 0.1)")
    ap.add_argument("--out", default=os.path.join(ROOT, "experiments", "results"))
    args = ap.parse_args()
    if not os.path.isdir(GALLERY):
        print(f"PrusaSlicer's shape gallery {GALLERY} is not installed (apt-get install prusa-slicer); nothing written",
              file=sys.stderr)
        return 1
    one("pyramid", 1.0)  # warm-up: trimesh's import and numba's kernel cache stay out of the timings
    rows = [one(name, args.spacing) for name in SHAPES]
    import trimesh

    from nozzlepath import __version__

    keys = list(rows[0])
    buf = io.StringIO()
    w = csv.DictWriter(buf, keys, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    md = [f"# PrusaSlicer's shape gallery as Z-maps at {args.spacing:g} mm", "",
          "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    md += ["| " + " | ".join(str(r[k]) for k in keys) + " |" for r in rows]
    md += ["", f"Times in seconds on {platform.machine()} ({os.cpu_count()} CPUs, load average "
           f"{os.getloadavg()[0]:.1f}), single thread; rays = trimesh's RayMeshIntersector straight down at "
           f"{N_RAYS} random nodes (max |ours - rays| over them, NaN pattern equal: rays_nan_agree); check = "
           "nozzlepath's printability check with the default nozzle (40 deg cone, 2 mm), tol 0.01 mm.",
           "", f"nozzlepath {__version__}, trimesh {trimesh.__version__}, numpy {np.__version__}, "
           f"Python {platform.python_version()}"]
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "mesh_gallery.csv"), "w") as fh:
        fh.write(buf.getvalue())
    with open(os.path.join(args.out, "mesh_gallery.md"), "w") as fh:
        fh.write("\n".join(md) + "\n")
    with open(os.path.join(args.out, "mesh_gallery.cmd"), "w") as fh:
        fh.write("python experiments/mesh_gallery.py " + " ".join(shlex.quote(a) for a in sys.argv[1:]) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
