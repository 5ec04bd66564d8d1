"""What constant step lengths do on the evaluation's tops: the ceiling of a step policy against greedy, measured.

    python experiments/fall_line_ceiling.py [--eval experiments/results/fall_line/eval.json] \
        [--out experiments/results/fall_line/ceiling.csv]

For every top of an ``envs.evaluate`` JSON (its default seeded tops, regenerated from their seeds), the whole
top is planned in ``FallLineTopEnv`` (continuous, default arguments) with each constant step fraction of
``FRACTIONS`` (of lambda_max = 2 mm); the interior RMS is the environment's (the simulator's for these beads,
to 3e-4 relative) and the time is the runs' motion-model time plus the greedy file's travels (the file's time
less its runs', from the JSON). Prints, per fraction and for the best fraction per top, the mean of RMS x time
against greedy's (from the JSON); writes one row per top.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from envs.fall_line_top import FallLineTopEnv  # noqa: E402
from envs.tops import TopSpec, random_top  # noqa: E402
from nozzlepath.fileio import write_text_atomic  # noqa: E402

FRACTIONS = (0.0125, 0.03125, 0.0625, 0.125, 0.25)
RESULTS = os.path.join(ROOT, "experiments", "results", "fall_line")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--eval", default=os.path.join(RESULTS, "eval.json"))
    p.add_argument("--out", default=os.path.join(RESULTS, "ceiling.csv"))
    args = p.parse_args(argv)
    with open(args.eval, encoding="utf-8") as fh:
        doc = json.load(fh)
    rows = []
    for x in doc["surfaces"]:
        seed = int(x["surface"].split("-")[0].removeprefix("seed"))
        zmap, kind = random_top(np.random.default_rng(seed), TopSpec())
        g = x["policies"]["greedy"]
        travel = g["time_s"] - g["runs_time_s"]
        env = FallLineTopEnv(surfaces=[zmap], continuous=True)
        learned = x["policies"]["learned"]
        row = {"surface": x["surface"], "kind": kind, "greedy_rms_mm": g["rms_mm"], "greedy_time_s": g["time_s"],
               "learned_rms_mm": learned["rms_mm"], "learned_time_s": learned["time_s"]}
        for f in FRACTIONS:
            env.reset(options={"surface_index": 0})
            while True:
                _, _, terminated, _, info = env.step(env.action_for_fraction(f))
                if terminated:
                    break
            row[f"rms_mm_f{f:g}"], row[f"time_s_f{f:g}"] = info["rms_mm"], info["time_s"] + travel
        best = min(FRACTIONS, key=lambda f: row[f"rms_mm_f{f:g}"] * row[f"time_s_f{f:g}"])
        row.update(best_fraction=best, best_rms_mm=row[f"rms_mm_f{best:g}"], best_time_s=row[f"time_s_f{best:g}"])
        rows.append(row)
    greedy = np.mean([r["greedy_rms_mm"] * r["greedy_time_s"] for r in rows])
    for label, rms, time in [(f"constant {f:g}", f"rms_mm_f{f:g}", f"time_s_f{f:g}") for f in FRACTIONS] + [
            ("best constant per top", "best_rms_mm", "best_time_s"), ("learned", "learned_rms_mm", "learned_time_s")]:
        for kind in ("all", "terrain", "smooth+mesh"):
            sel = [r for r in rows if kind == "all" or (r["kind"] == "terrain") == (kind == "terrain")]
            base = np.mean([r["greedy_rms_mm"] * r["greedy_time_s"] for r in sel]) if kind != "all" else greedy
            gain = 1 - np.mean([r[rms] * r[time] for r in sel]) / base
            print(f"{label:24} {kind:12} ({len(sel):2d} tops): mean RMS x time {100 * gain:+.1f} % against greedy")
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(args.out, buf.getvalue())
    return 0


if __name__ == "__main__":
    sys.exit(main())
