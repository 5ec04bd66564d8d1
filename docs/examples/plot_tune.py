"""
Tuning the path parameters
==========================

:func:`optim.tune.tune` chooses the raster's pick spacing band by band, and the step length lambda_max, so that
the predicted scallop between neighbouring beads stays under a target and the chords stay within the tolerance,
at the fewest NL-points (a geometric program, solved with cvxpy). Here on a small wave, 16 x 16 mm at 0.1 mm, for
four scallop targets: a looser target spreads the passes, and in each band the spacing is the widest whose
predicted scallop meets the target where the surface slopes across the passes.
"""

import matplotlib.pyplot as plt
import numpy as np

from nozzlepath import Nozzle, ZMap, nl_surface
from optim.tune import TuneParams, tune

# %%
# The design surface: a wave across the passes (along y), steepest in the middle of the plate.
h = 0.1
x = np.arange(0.0, 16.0 + h / 2, h)
X, Y = np.meshgrid(x, x)
zmap = ZMap(2.0 + 0.8 * np.sin(np.pi * Y / 16.0) ** 2, spacing_mm=h)
nls = nl_surface(zmap, Nozzle())

# %%
# One tune per target; each gives a pick schedule (v_from, spacing) per band and the planner output it predicts.
targets_mm = (0.01, 0.02, 0.03, 0.05)
results = {s: tune(nls, TuneParams(scallop_mm=s, n_bands=6, min_spacing_mm=0.1)) for s in targets_mm}
for s, r in results.items():
    print(f"scallop <= {s} mm: lambda_max {r.lambda_max_mm:.3f} mm, {r.prediction.lines} passes, "
          f"{r.prediction.nl_points} NL-points predicted")

# %%
# The chosen spacing across the part (left) and the predicted scallop per band (right).
fig, (ax_s, ax_c) = plt.subplots(1, 2, figsize=(10, 3.8), layout="constrained")
for s, r in results.items():
    v_from = [v for v, _ in r.pick_schedule_mm] + [16.0]
    spacing = [sp for _, sp in r.pick_schedule_mm]
    ax_s.stairs(spacing, v_from, baseline=None, label=f"scallop <= {s} mm")
    ax_c.stairs(r.scallop_pred_mm, v_from, baseline=None)
ax_s.set(xlabel="y across the passes (mm)", ylabel="pick spacing (mm)", title="chosen spacing per band")
ax_c.set(xlabel="y across the passes (mm)", ylabel="scallop (mm)", title="predicted scallop", yscale="log")
ax_s.legend(fontsize=8)
plt.show()
