"""
Slicing the shipped dome
========================

``examples/dome.stl`` is a spherical dome, 40 x 40 mm, as a closed mesh: what ``nozzlepath slice`` slices in the
README's first command. Here its top is read as a Z-map on a coarse 0.5 mm grid (the command's default is 0.1 mm)
and sliced into a whole part: planar layers for the body and three conformal shells on top whose top one follows
the dome. The section through the middle shows every bead crossing it, from its bottom to its top.
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import nozzlepath
from nozzlepath import load_surface
from nozzlepath.paths.part.slice import slice_part
from nozzlepath.plot.slice import plot_slice

# %%
# The mesh's exact top envelope as heights S(x, y) in mm on a square grid (row = y, column = x), NaN where there
# is no material. The STL lies in the checkout beside the package.
stl = Path(nozzlepath.__file__).resolve().parents[1] / "examples" / "dome.stl"
zmap = load_surface(stl, spacing_mm=0.5)
print(zmap.shape, f"{np.nanmax(zmap.z):.2f} mm high")

# %%
# Slice it with the defaults: 0.2 mm planar layers, three 0.1 mm shells, fall-line paths on the top shell.
part = slice_part(zmap)
print(f"{part.n_layers} planar layers, {part.n_shells} shells, {len(part.runs)} runs")

# %%
# :func:`nozzlepath.plot.slice.plot_slice` draws the section through the middle (each bead that crosses it as a
# bar from its bottom to its top, coloured by what it is) and the top shell's runs in plan view. It returns a
# matplotlib Figure without touching pyplot; ``plt.figure(fig)`` hands it to pyplot to be shown.
fig = plot_slice(part, zmap)
plt.figure(fig)
plt.show()
