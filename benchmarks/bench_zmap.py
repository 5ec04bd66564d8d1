"""Mesh -> Z-map: nozzlepath's exact top-envelope rasteriser next to trimesh's ray casting, on the same nodes.

The mesh: a closed 100 x 100 mm terrain solid (waves on a 500 x 500 vertex grid, flat bottom, side walls),
999,996 triangles, written as a binary STL. Each measurement runs in a fresh process, so peak memory
(ru_maxrss above the process's baseline after imports and mesh creation) belongs to that one computation.

ours      nozzlepath.surface.mesh.mesh_zmap on the triangles (rasterise, NaN fill, placement), best of 3
load      nozzlepath.load_surface on the STL file: read with trimesh, checks (open edges, sizes), rasterise
rays      trimesh.ray.ray_triangle.RayMeshIntersector (trimesh's own ray query; no embree here), one ray cast
          straight down per node on a random subsample of the same grid's nodes, timed and scaled to all
          nodes (a ray's cost does not depend on the others); its peak memory is that of the subsample

    python benchmarks/bench_zmap.py              # 20,000 rays per spacing
    python benchmarks/bench_zmap.py --rays 100000
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

from _machine import print_machine

CASES = (0.05, 0.1)

CHILD = r"""
import json, resource, sys, time
import numpy as np
what, h, n_rays, stl = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
from nozzlepath import ZMap, load_surface
from nozzlepath.surface.mesh import MeshParams, grid_nodes, mesh_zmap
from nozzlepath.surface.stl import zmap_solid_triangles
n = 500
x = np.linspace(0.0, 100.0, n)
X, Y = np.meshgrid(x, x)
z = 5 + 2 * np.sin(X / 7) * np.cos(Y / 11) + 0.5 * np.sin((X + 2 * Y) / 3)
tri = zmap_solid_triangles(ZMap(z, x[1] - x[0]), 0.0)
if what == "ours":
    mesh_zmap(zmap_solid_triangles(ZMap(z[:20, :20], x[1] - x[0]), 0.0), MeshParams(1.0))  # compile (cached)
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
out = {"triangles": int(len(tri))}
if what in ("ours", "load"):
    dt = cpu = float("inf")
    for _ in range(3 if what == "ours" else 1):
        t0, c0 = time.perf_counter(), time.process_time()
        zm = mesh_zmap(tri, MeshParams(h)) if what == "ours" else load_surface(stl, spacing_mm=h)
        dt, cpu = min(dt, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    out.update(seconds=dt, cpu_s=cpu, shape=list(zm.shape), nodes=int(zm.z.size))
    if what == "ours":  # the subsample's heights, for the comparison with the rays
        rng = np.random.default_rng(0)
        pick = rng.choice(zm.z.size, size=min(n_rays, zm.z.size), replace=False)
        np.save(stl + f".{h}.ours.npy", zm.z.ravel()[pick] + tri[..., 2].min())
else:
    import trimesh
    from trimesh.ray.ray_triangle import RayMeshIntersector
    xs = grid_nodes(tri[..., 0].min(), tri[..., 0].max(), h)
    ys = grid_nodes(tri[..., 1].min(), tri[..., 1].max(), h)
    rng = np.random.default_rng(0)
    pick = rng.choice(xs.size * ys.size, size=min(n_rays, xs.size * ys.size), replace=False)
    i, j = np.divmod(pick, xs.size)
    mesh = trimesh.Trimesh(tri.reshape(-1, 3), np.arange(3 * len(tri)).reshape(-1, 3), process=False)
    t0, c0 = time.perf_counter(), time.process_time()
    origins = np.stack([xs[j], ys[i], np.full(pick.size, tri[..., 2].max() + 1.0)], axis=1)
    dirs = np.tile([0.0, 0.0, -1.0], (pick.size, 1))
    loc, idx, _ = RayMeshIntersector(mesh).intersects_location(origins, dirs, multiple_hits=False)
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    hit = np.full(pick.size, np.nan)
    hit[idx] = loc[:, 2]
    ours = np.load(stl + f".{h}.ours.npy")
    scale = xs.size * ys.size / pick.size
    out.update(seconds=dt * scale, cpu_s=cpu * scale, measured_s=dt, rays=int(pick.size),
               nodes=int(xs.size * ys.size), max_diff_mm=float(np.nanmax(np.abs(hit - ours))),
               nan_agree=bool(np.array_equal(np.isnan(hit), np.isnan(ours))))
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
out["extra_mb"] = (peak - base) / 1024
print(json.dumps(out))
"""


def measure(what, h, n_rays, stl):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                         env.get("PYTHONPATH", "")])
    r = subprocess.run([sys.executable, "-c", CHILD, what, str(h), str(n_rays), stl], capture_output=True,
                       text=True, env=env, check=False)
    if r.returncode != 0:
        raise SystemExit(f"{what} at {h} mm failed:\n{r.stderr}")
    return json.loads(r.stdout)


def write_stl(path) -> None:
    code = ("import numpy as np, sys; from nozzlepath import ZMap; from nozzlepath.surface.stl import write_zmap_stl;"
            "x = np.linspace(0.0, 100.0, 500); X, Y = np.meshgrid(x, x);"
            "z = 5 + 2 * np.sin(X / 7) * np.cos(Y / 11) + 0.5 * np.sin((X + 2 * Y) / 3);"
            "write_zmap_stl(sys.argv[1], ZMap(z, x[1] - x[0]), base_mm=5.0)")
    subprocess.run([sys.executable, "-c", code, path], check=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rays", type=int, default=20_000, help="rays cast per spacing (a subsample of the nodes)")
    args = ap.parse_args()
    print_machine()
    with tempfile.TemporaryDirectory() as tmp:
        stl = os.path.join(tmp, "terrain.stl")
        write_stl(stl)
        rows = []
        for h in CASES:
            ours = measure("ours", h, args.rays, stl)
            load = measure("load", h, args.rays, stl)
            rays = measure("rays", h, args.rays, stl)
            rows.append((h, ours, load, rays))
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print(f"{'h mm':>5} {'grid':>11} {'triangles':>9} | {'ours s':>6} {'cpu s':>6} {'MB':>4} | {'load s':>6} "
          f"{'cpu s':>6} {'MB':>4} | {'rays s':>7} {'cpu s':>7} {'MB':>4} {'rays':>6} | {'speed-up':>8} | "
          f"max |ours - rays| mm")
    for h, ours, load, rays in rows:
        grid = f"{ours['shape'][1]}x{ours['shape'][0]}"
        agree = f"{rays['max_diff_mm']:.1e}" + ("" if rays["nan_agree"] else " (NaN differ)")
        print(f"{h:>5} {grid:>11} {ours['triangles']:>9} | {ours['seconds']:>6.2f} {ours['cpu_s']:>6.2f} "
              f"{ours['extra_mb']:>4.0f} | {load['seconds']:>6.2f} {load['cpu_s']:>6.2f} {load['extra_mb']:>4.0f} | "
              f"{rays['seconds']:>7.0f} {rays['cpu_s']:>7.0f} {rays['extra_mb']:>4.0f} {rays['rays']:>6} | "
              f"{rays['cpu_s'] / ours['cpu_s']:>7.0f}x | {agree}")
    print("\nours = mesh_zmap on the triangles (best of 3); load = load_surface on the binary STL (read, checks, "
          "rasterise); rays = trimesh's RayMeshIntersector, one ray per node on a random subsample of the grid's "
          "nodes (column 'rays'), time scaled to all nodes, MB for the subsample; speed-up = rays cpu s / ours cpu s; "
          "MB = peak RSS growth; s = wall, cpu s = process CPU time; single thread.")


if __name__ == "__main__":
    main()
