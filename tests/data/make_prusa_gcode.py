"""Regenerate the small real PrusaSlicer G-code files the tests read (run from the repository root).

    python tests/data/make_prusa_gcode.py

Needs ``prusa-slicer`` on PATH (Debian: ``apt-get install -y --no-install-recommends prusa-slicer``;
these files came from PrusaSlicer 2.5.0). Each part is a Z-map (saved next to its G-code as .npy,
spacing 0.1 mm, node (0, 0) at x = y = 0) turned into a watertight STL with a flat bottom 1 mm below
its lowest point, sliced at 0.2 mm layers and centred at (100, 100): grid node (0, 0) is at G-code
XY (100 - 4, 100 - 4) for the 8 x 8 mm parts (100 - 5 for the 10 x 10 mm post), and design height z at
G-code Z = z - bottom.
"""

import os
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

from nozzlepath.fileio import write_npy_atomic  # noqa: E402
from nozzlepath.surface.stl import write_zmap_stl  # noqa: E402
from nozzlepath.surface.zmap import ZMap  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def parts():
    y, x = np.mgrid[0:81, 0:81] * 0.1
    py, px = np.mgrid[0:101, 0:101] * 0.1
    return {
        "bump": 2.0 + 0.8 * np.exp(-((x - 4) ** 2 + (y - 4) ** 2) / 8),
        "flat": np.full((81, 81), 1.5),
        # a 10 x 10 mm plate 1 mm thick with a 2 x 2 mm post 6 mm tall: travels at layer height around a tall feature
        "post": np.where((abs(px - 5) <= 1.0) & (abs(py - 5) <= 1.0), 6.0, 1.0),
    }


def main():
    runs = (("bump", "bump_prusa_abs_e.gcode", []), ("bump", "bump_prusa_rel_e.gcode", ["--use-relative-e-distances"]),
            ("flat", "flat_prusa.gcode", []), ("post", "post_prusa.gcode", []))
    with tempfile.TemporaryDirectory() as tmp:
        for name, z in parts().items():
            write_npy_atomic(os.path.join(HERE, f"{name}.npy"), z)
            write_zmap_stl(os.path.join(tmp, f"{name}.stl"), ZMap(z, 0.1), base_mm=1.0)
        for name, out, extra in runs:
            cmd = ["prusa-slicer", "--export-gcode", "--layer-height", "0.2", "--first-layer-height", "0.2",
                   "--center", "100,100", *extra, "-o", os.path.join(HERE, out), os.path.join(tmp, f"{name}.stl")]
            subprocess.run(cmd, check=True, capture_output=True)


if __name__ == "__main__":
    main()
