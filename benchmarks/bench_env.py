"""Environment steps per second of the step-length environments, on one core.

    python benchmarks/bench_env.py [--steps 20000] [--seed 0]

Target (issue 6): at least 10,000 steps/s on one core. Numba runs single-threaded here
(NUMBA_NUM_THREADS=1 unless set). Each row runs ``--steps`` steps of one policy through
``gymnasium.make`` (TimeLimit, order and passive checkers included) or the bare class, with the
resets it needs (each reset draws a 16 x 16 mm random surface and computes its NL-surface);
"steps/s" counts everything, "steps/s w/o reset" leaves the reset time out.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import gymnasium as gym  # noqa: E402

import envs  # noqa: E402
from envs.step_length import StepLengthEnv  # noqa: E402


def measure(env, policy, n_steps: int, seed: int) -> dict:
    """Run n_steps steps (resetting as episodes end): total seconds, seconds spent in resets, resets."""
    t0 = time.perf_counter()
    env.reset(seed=seed)
    t_reset = time.perf_counter() - t0
    resets = 1
    for _ in range(n_steps):
        _, _, terminated, truncated, _ = env.step(policy(env))
        if terminated or truncated:
            t1 = time.perf_counter()
            env.reset()
            t_reset += time.perf_counter() - t1
            resets += 1
    return {"total_s": time.perf_counter() - t0, "reset_s": t_reset, "resets": resets}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)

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
    ]
    warm = StepLengthEnv()
    warm.reset(seed=args.seed)  # compile / load the numba caches outside the timings
    warm.step(0)
    head = ("environment", "policy", "steps", "resets", "steps/s", "w/o reset", "ms/reset")
    print("{:38} {:7} {:>7} {:>6} {:>9} {:>10} {:>9}".format(*head))
    for label, make, pname, policy in cases:
        env = make()
        env.action_space.seed(args.seed)
        env.presampled = [env.action_space.sample() for _ in range(4096)]
        env.counter = itertools.count()
        r = measure(env, policy, args.steps, args.seed)
        step_s = r["total_s"] - r["reset_s"]
        print(f"{label:38} {pname:7} {args.steps:7d} {r['resets']:6d} {args.steps / r['total_s']:9.0f} "
              f"{args.steps / step_s:10.0f} {1e3 * r['reset_s'] / r['resets']:9.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
