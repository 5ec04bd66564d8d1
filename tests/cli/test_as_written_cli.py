"""`nozzlepath plan` on a surface with jumps: the file it writes, read back, judged by the brute-force C-space."""

import json

import judge
import numpy as np
import pytest

from nozzlepath import Nozzle
from nozzlepath.cli import main

H = 0.2
BLOCK = ["--block", "20x16", "--block-height", "6"]


@pytest.mark.parametrize("printer", [["--printer", "none"], ["--offset", "80.25,90.5"]])
def test_plan_writes_a_file_the_judge_finds_collision_free(tmp_path, printer):
    z = judge.post_on_plate(h=H)
    src, out, rep = tmp_path / "post.npy", tmp_path / "post.gcode", tmp_path / "post.json"
    np.save(src, z)
    args = ["plan", str(src), "--spacing", str(H), "-o", str(out), "--json", str(rep), "--quiet",
            "--allow-unprintable", "--clearance", "0", "--angle", "15", *BLOCK, *printer]
    assert main(args) == 0
    report = json.loads(rep.read_text())
    assert {"n_fill_lines", "n_short_runs", "short_run_length_mm"} <= set(report)
    assert report["n_short_runs"] > 0  # the crumbs between the block's and the cone's jumps are left out
    offset = (80.25, 90.5) if "--offset" in printer else (0.0, 0.0)
    nozzle = Nozzle(block_size_mm=(20.0, 16.0), block_height_mm=6.0)
    v = judge.judge(out.read_text(), z, H, nozzle, report["tol_mm"], offset=offset)
    assert v.n_travel_over == 0 and v.n_extrude_over == 0, v
