"""Record Klipper's planner times for the G-code files the motion-model tests read (run from the repository root).

    python tests/data/make_klipper_times.py

Needs Klipper's batch runner (``../shared/tools/klipper/run.sh``, or NOZZLEPATH_KLIPPER=its folder) and gcc.
Writes, next to this script: ``klipper_random.gcode`` (300 random moves, retractions and Z changes),
``klipper_slice_bump.gcode`` (``nozzlepath slice tests/data/bump.npy --printer ender3``) and
``klipper_times.json``: per file, the Klipper config, its limits as the estimator reads them, Klipper's time for
the file's body and for its start block (homing and heating; the estimate, like a slicer's, has neither), so the
tests compare the estimate with the real firmware's planner in a plain clone, without Klipper.
"""

import importlib.util
import json
import math
import os
import subprocess
import sys
import tempfile
from dataclasses import asdict

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
_spec = importlib.util.spec_from_file_location("time_vs_klipper",
                                               os.path.join(ROOT, "experiments", "time_vs_klipper.py"))
tvk = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tvk)


def random_file(rng) -> str:
    lines, x, y, e = ["G28", "G90", "M82", "G92 E0", "G1 Z5 F600"], 100.0, 100.0, 0.0
    for k in range(300):
        x1, y1 = (float(np.clip(c + rng.normal(0, 8), 5, 200)) for c in (x, y))
        if k % 50 == 0:
            lines.append(f"G0 Z{rng.uniform(1, 20):.3f} F3000")
        if k % 20 == 0:
            lines += [f"G1 E{e - 1:.4f} F2400", f"G0 X{x1:.3f} Y{y1:.3f} F9000", f"G1 E{e:.4f} F2400"]
        else:
            e += 0.03 * math.hypot(x1 - x, y1 - y)
            lines.append(f"G1 X{x1:.3f} Y{y1:.3f} E{e:.4f} F{int(rng.choice([1200, 3000, 6000]))}")
        x, y = x1, y1
    return "\n".join(lines) + "\n"


def slice_file(work: str) -> str:
    out = os.path.join(work, "bump.gcode")
    subprocess.run([sys.executable, "-m", "nozzlepath", "slice", os.path.join(HERE, "bump.npy"), "-o", out,
                    "--printer", "ender3", "--quiet"], check=True, cwd=ROOT)
    with open(out) as fh:
        return fh.read()


def main() -> int:
    printer = "ender3"
    limits = tvk.klipper_limits(os.path.join(tvk.KLIPPER, "cfg", f"{printer}.cfg"))
    record = {"command": "python tests/data/make_klipper_times.py", "files": {}}
    with tempfile.TemporaryDirectory() as work:
        texts = {"klipper_random.gcode": random_file(np.random.default_rng(3)),
                 "klipper_slice_bump.gcode": slice_file(work)}
        for name, text in texts.items():
            start, body = ("G28\n", text) if name == "klipper_random.gcode" else tvk.split_start(text)
            with open(os.path.join(HERE, name), "w") as fh:
                fh.write(body)
            start_path = os.path.join(work, "start.gcode")
            with open(start_path, "w") as fh:
                fh.write(start)
            record["files"][name] = {
                "klipper_config": printer, "limits": asdict(limits),
                "klipper_total_s": tvk.klipper_time(printer, os.path.join(HERE, name)),
                "klipper_start_s": tvk.klipper_time(printer, start_path)}
    with open(os.path.join(HERE, "klipper_times.json"), "w") as fh:
        json.dump(record, fh, indent=2, sort_keys=True)
        fh.write("\n")
    print(json.dumps(record["files"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
