"""Environment steps per second of the step-length and fall-line top environments beside CartPole-v1, on one core.

    python benchmarks/bench_env.py [--steps 20000] [--seed 0]

Target (issue 6): at least 10,000 steps/s on one core. Numba runs single-threaded here
(NUMBA_NUM_THREADS=1 unless set). Each row runs ``--steps`` steps of one policy through
``gymnasium.make`` (TimeLimit, order and passive checkers included) or the bare class, with the
resets it needs (each reset draws a 16 x 16 mm random surface and computes its NL-surface; the fall-line top's an
8 x 8 mm seeded top, its NL-surface and its streamlines); CartPole-v1 (Gymnasium's reference) runs in the same
process as the yardstick;
"steps/s" counts everything, "steps/s w/o reset" leaves the reset time out; "steps/cpu-s" and "cpu ms/reset"
divide by the process's CPU time instead, the figures that hold on a shared machine under load.

Memory: RSS of a fresh process after 10,000 random steps (and 200,000 with ``--long``, about a minute), with
numba's default thread count (all cores) unless NUMBA_NUM_THREADS is set, since the parallel kernels' leak
under the TBB threading layer showed only with several threads (issue 13).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import time

USER_THREADS = os.environ.get("NUMBA_NUM_THREADS")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import gymnasium as gym  # noqa: E402
from _machine import print_machine  # noqa: E402

import envs  # noqa: E402
from envs.fall_line_top import FallLineTopEnv  # noqa: E402
from envs.step_length import StepLengthEnv  # noqa: E402


def measure(env, policy, n_steps: int, seed: int) -> dict:
    """Run n_steps steps (resetting as episodes end): total and reset seconds (wall and CPU), resets."""
    t0, c0 = time.perf_counter(), time.process_time()
    env.reset(seed=seed)
    t_reset, c_reset = time.perf_counter() - t0, time.process_time() - c0
    resets = 1
    for _ in range(n_steps):
        _, _, terminated, truncated, _ = env.step(policy(env))
        if terminated or truncated:
            t1, c1 = time.perf_counter(), time.process_time()
            env.reset()
            t_reset += time.perf_counter() - t1
            c_reset += time.process_time() - c1
            resets += 1
    return {"total_s": time.perf_counter() - t0, "reset_s": t_reset, "resets": resets,
            "cpu_s": time.process_time() - c0, "reset_cpu_s": c_reset}


MEMORY_CHILD = r"""
import json, os, sys
import gymnasium as gym
import envs

def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20

env_id, seed, marks = sys.argv[1], int(sys.argv[2]), [int(v) for v in sys.argv[3].split(",")]
env = gym.make(env_id)
env.action_space.seed(seed)
actions = [env.action_space.sample() for _ in range(4096)]
env.reset(seed=seed)
env.step(actions[0])  # caches loaded, threads started
out = {"start_mb": rss_mb(), "resets": 1, "marks": {}}
done = 0
for mark in marks:
    for k in range(done, mark):
        _, _, terminated, truncated, _ = env.step(actions[k % len(actions)])
        if terminated or truncated:
            env.reset()
            out["resets"] += 1
    done = mark
    out["marks"][mark] = {"rss_mb": rss_mb(), "resets": out["resets"]}
print(json.dumps(out))
"""


def memory_rows(marks, seed: int):
    """RSS after each step count in ``marks``, one fresh process per environment (threads as the user set)."""
    env = dict(os.environ)
    if USER_THREADS is None:
        env.pop("NUMBA_NUM_THREADS", None)
    print(f"\nmemory (fresh process, random actions, NUMBA_NUM_THREADS={USER_THREADS or 'unset: all cores'}):")
    print("{:26} {:>8} {:>7} {:>9} {:>9} {:>16}".format("environment", "steps", "resets", "start MB", "RSS MB",
                                                         "KB/reset from 10k"))
    for env_id in envs.ENV_IDS + envs.FALL_LINE_IDS:
        cmd = [sys.executable, "-c", MEMORY_CHILD, env_id, str(seed), ",".join(map(str, marks))]
        r = json.loads(subprocess.run(cmd, capture_output=True, text=True, env=env, check=True).stdout)
        first = r["marks"][str(marks[0])]
        for mark, m in r["marks"].items():
            # growth per reset once the allocator has settled (the first 10k steps size its arenas)
            per_reset = 1024 * (m["rss_mb"] - first["rss_mb"]) / max(m["resets"] - first["resets"], 1)
            growth = "" if m is first else f"{per_reset:16.1f}"
            print(f"{env_id.split('/')[-1]:26} {int(mark):8d} {m['resets']:7d} {r['start_mb']:9.1f} "
                  f"{m['rss_mb']:9.1f} {growth}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--long", action="store_true", help="memory rows after 200,000 steps too (about a minute)")
    args = p.parse_args(argv)
    print_machine()

    def sample(env):
        """Random actions drawn before the timing (a Box's sample() alone costs about 17 us)."""
        return env.presampled[next(env.counter) % len(env.presampled)]

    def greedy(env):
        return env.unwrapped.greedy_action()

    cases = [
        ("StepLength-v0 (gym.make)", lambda: gym.make(envs.ENV_IDS[0]), "random", sample),
        ("StepLengthContinuous-v0 (gym.make)", lambda: gym.make(envs.ENV_IDS[1]), "random", sample),
        ("StepLengthEnv (bare class)", lambda: StepLengthEnv(), "random", sample),
        ("StepLength-v0 (gym.make)", lambda: gym.make(envs.ENV_IDS[0]), "greedy", greedy),
        ('StepLength-v0, line_check="planner"', lambda: gym.make(envs.ENV_IDS[0], line_check="planner"), "random",
         sample),
        ("FallLineTop-v0 (gym.make)", lambda: gym.make(envs.FALL_LINE_IDS[0]), "random", sample),
        ("FallLineTopContinuous-v0 (gym.make)", lambda: gym.make(envs.FALL_LINE_IDS[1]), "random", sample),
        ("FallLineTopEnv (bare class)", lambda: FallLineTopEnv(), "random", sample),
        ("FallLineTop-v0 (gym.make)", lambda: gym.make(envs.FALL_LINE_IDS[0]), "greedy", greedy),
        ("CartPole-v1 (gym.make)", lambda: gym.make("CartPole-v1"), "random", sample),
    ]
    for warm in (StepLengthEnv(), FallLineTopEnv()):
        warm.reset(seed=args.seed)  # compile / load the numba caches outside the timings
        warm.step(0)
    head = ("environment", "policy", "steps", "resets", "steps/s", "w/o reset", "ms/reset", "steps/cpu-s",
            "cpu ms/reset")
    print("{:38} {:7} {:>7} {:>6} {:>9} {:>10} {:>9} {:>12} {:>12}".format(*head))
    for label, make, pname, policy in cases:
        env = make()
        env.action_space.seed(args.seed)
        env.presampled = [env.action_space.sample() for _ in range(4096)]
        env.counter = itertools.count()
        r = measure(env, policy, args.steps, args.seed)
        step_s = r["total_s"] - r["reset_s"]
        print(f"{label:38} {pname:7} {args.steps:7d} {r['resets']:6d} {args.steps / r['total_s']:9.0f} "
              f"{args.steps / step_s:10.0f} {1e3 * r['reset_s'] / r['resets']:9.1f} {args.steps / r['cpu_s']:12.0f} "
              f"{1e3 * r['reset_cpu_s'] / r['resets']:12.1f}")
    memory_rows([10_000, 200_000] if args.long else [10_000], args.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
