"""Write examples/dome.stl: the shipped dome (examples/dome.npy, 40 x 40 mm) as a closed mesh, as a slicer user has it.

Every 10th node of the 0.1 mm dome (a 1 mm triangulation; the flat facets stay within 0.005 mm of the sphere)
becomes the top of a watertight solid with a flat bottom 1 mm below its lowest point (nozzlepath.surface.stl).
Deterministic: the same script gives the same bytes.

    python examples/make_dome_stl.py
    nozzlepath plan examples/dome.stl -o dome.gcode      # reads the mesh at the default 0.1 mm spacing
"""

import os

import numpy as np

from nozzlepath import ZMap
from nozzlepath.surface.stl import write_zmap_stl

HERE = os.path.dirname(os.path.abspath(__file__))

if __name__ == "__main__":
    dome = np.load(os.path.join(HERE, "dome.npy"))
    write_zmap_stl(os.path.join(HERE, "dome.stl"), ZMap(dome[::10, ::10], 1.0), base_mm=1.0)
