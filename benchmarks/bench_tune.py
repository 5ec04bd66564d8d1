"""How long the tuner takes on the shared 401 x 401 surfaces, stage by stage.

    python benchmarks/bench_tune.py [SURFACE.npy ...] [--repeat 3]

Target (issue 5): the GP solve well under a second on a 401 x 401 surface; one compiled DPP problem
re-solved per raster angle. Columns (best of ``--repeat``): the NL-surface's derivatives, the per-band
geometry of one angle, the first solve (cvxpy compiles the DPP problem) and a re-solve with another
angle's data (the compiled problem reused), and the whole ``tune`` with ``--angle auto`` (12 angles).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from _machine import print_machine  # noqa: E402

from nozzlepath.cspace.nlsurface import nl_surface  # noqa: E402
from nozzlepath.cspace.nozzle import Nozzle  # noqa: E402
from nozzlepath.surface.zmap import load_zmap  # noqa: E402
from optim.geometry import measure_bands, perimeter_geometry, surface_derivatives  # noqa: E402
from optim.model import TuneModel  # noqa: E402
from optim.tune import TuneParams, default_bead_height_mm, model_data, tune  # noqa: E402

SHARED = os.path.join(ROOT, "examples")


def best_of(repeat, func):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = func()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("surfaces", nargs="*",
                   default=[os.path.join(SHARED, f"{n}.npy") for n in ("dome", "wave", "saddle")])
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args(argv)
    print_machine()
    params = TuneParams()
    print(f"{'surface':<10} {'grid':>9} {'deriv ms':>9} {'geom/angle ms':>14} {'1st solve ms':>13} "
          f"{'re-solve ms':>12} {'tune auto s':>12}")
    for path in args.surfaces:
        nls = nl_surface(load_zmap(path), Nozzle())
        bead_h = default_bead_height_mm(nls, params.width_mm)
        t_d, deriv = best_of(args.repeat, lambda: surface_derivatives(nls))  # noqa: B023
        perim = perimeter_geometry(nls)
        band_args = (params.n_bands, params.n_bins, params.lambda_cap_mm, params.scallop_percentile)
        t_g, geom0 = best_of(args.repeat, lambda: measure_bands(deriv, 0.0, *band_args))  # noqa: B023
        geom1 = measure_bands(deriv, 45.0, *band_args)
        d0, d1 = model_data(geom0, perim, params, bead_h), model_data(geom1, perim, params, bead_h)
        first = []
        for _ in range(args.repeat):
            model = TuneModel(params.n_bands, params.n_bins)
            first.append(model.solve(d0).solve_time_s)
        resolve = min(model.solve(d1 if k % 2 == 0 else d0).solve_time_s for k in range(2 * args.repeat))
        t_all, _ = best_of(args.repeat, lambda: tune(nls, TuneParams(angle_deg=None)))  # noqa: B023
        name = os.path.splitext(os.path.basename(path))[0]
        shape = f"{nls.zmap.shape[0]}x{nls.zmap.shape[1]}"
        print(f"{name:<10} {shape:>9} {1e3 * t_d:>9.1f} {1e3 * t_g:>14.1f} {1e3 * min(first):>13.1f} "
              f"{1e3 * resolve:>12.1f} {t_all:>12.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
