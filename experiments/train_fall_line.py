"""Train a step policy on the fall-line top (PPO, or DQN off-policy on the discrete ladder), or sweep configs on Ray.

    python experiments/train_fall_line.py --algo ppo --n-timesteps 60000 --seed 0 [--log-folder FOLDER]
    python experiments/train_fall_line.py --sweep experiments/configs/fall_line_sweep.yaml [--address ray://HOST:10001]

One run: hyperparameters and environment arguments from a YAML file (``--config``, default
``experiments/configs/fall_line_<algo>.yaml``): ``env_id``, ``env_kwargs`` (``FallLineTopEnv`` arguments,
``top_spec``, ``nozzle`` and ``limits`` as mappings of their fields) and a section named after the algorithm with
the SB3 constructor arguments. Training runs on seeded tops (the env's seeds from ``--seed``); every
``--eval-freq`` steps the policy plans ``--eval-episodes`` fixed validation tops (seeds ``VALIDATION_SEED`` on,
the same for every run, never trained on, and not the evaluation's: ``envs.evaluate.DEFAULT_SEEDS``),
deterministically, and the model with the best mean return so far is kept as ``best_model.zip`` (returns in
``evaluations.npz``). The folder gets, together once training has finished, ``model.zip``,
``config.yaml`` (the resolved config, the arguments, the versions) and ``command.txt``. Torch runs on
``--torch-threads`` (1) threads; the machine is shared.

A sweep (``--sweep FILE``) needs Ray (``pip install 'nozzlepath[tune]'``): the file holds ``base`` (a config as
above, with ``algo``), ``grid`` (a mapping of dotted keys, e.g. ``ppo.learning_rate``, to lists of values, every
combination tried, ``seed`` among them) and ``n_timesteps``; Ray Tune runs the trials (``--max-concurrent`` at a
time, each on one CPU) on a local Ray started here, or on the cluster at ``--address``, each reporting its last
and best evaluation returns; the table of trials goes to ``--log-folder``/``sweep.csv`` and the best trial's
folder is printed. Without Ray only single runs work.
"""

from __future__ import annotations

import argparse
import copy
import csv
import io
import os
import shlex
import sys
import time

import numpy as np
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
for _path in (ROOT, HERE):
    if _path not in sys.path:
        sys.path.insert(0, _path)

import gymnasium  # noqa: E402
import stable_baselines3  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import DQN, PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback, CallbackList  # noqa: E402
from train_step_length import ProgressCallback, fresh_log_folder, load_config, make_env  # noqa: E402

import envs  # noqa: E402  (registers the environments)
from envs.evaluate import env_kwargs_from  # noqa: E402
from envs.fall_line_top import FallLineTopEnv  # noqa: E402
from envs.tops import random_top  # noqa: E402
from nozzlepath.fileio import write_bytes_atomic, write_text_atomic  # noqa: E402

ALGOS = {"ppo": PPO, "dqn": DQN}
DEFAULT_ENV_ID = {"ppo": envs.FALL_LINE_IDS[0], "dqn": envs.FALL_LINE_IDS[0]}
VALIDATION_SEED = 500_000


class ValidationCallback(BaseCallback):
    """Every ``every`` steps: the deterministic policy's mean return on fixed validation tops; the best model kept."""

    def __init__(self, surfaces, env_id: str, env_kwargs: dict, every: int, folder: str):
        super().__init__()
        continuous = env_id == envs.FALL_LINE_IDS[1]
        self.envs = [FallLineTopEnv(surfaces=[z], continuous=continuous, **env_kwargs) for z in surfaces]
        self.every, self.folder = every, folder
        self.timesteps, self.results, self.best = [], [], -np.inf

    def _on_step(self) -> bool:
        if self.n_calls % self.every == 0:
            self.evaluate()
        return True

    def evaluate(self) -> float:
        returns = []
        for env in self.envs:
            obs, _ = env.reset(options={"surface_index": 0})
            total = 0.0
            while True:
                obs, reward, terminated, truncated, _ = env.step(self.model.predict(obs, deterministic=True)[0])
                total += reward
                if terminated or truncated:
                    break
            returns.append(total)
        self.timesteps.append(self.num_timesteps)
        self.results.append(returns)
        np.savez(os.path.join(self.folder, "evaluations.npz"), timesteps=np.array(self.timesteps),
                 results=np.array(self.results))
        mean = float(np.mean(returns))
        if mean > self.best:
            self.best = mean
            self.model.save(os.path.join(self.folder, "best_model.zip"))
        return mean


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--algo", choices=sorted(ALGOS), default="ppo")
    p.add_argument("--config", help="YAML config (default experiments/configs/fall_line_<algo>.yaml)")
    p.add_argument("--n-timesteps", type=int, default=60_000, help="environment steps to train for")
    p.add_argument("--seed", type=int, default=0, help="seed of the training envs, the model and torch")
    p.add_argument("--n-envs", type=int, default=1, help="training environments (in this process)")
    p.add_argument("--log-folder", help="output folder (default: a fresh one under runs/fall_line/)")
    p.add_argument("--eval-freq", type=int, default=10_000, help="evaluate every this many steps")
    p.add_argument("--eval-episodes", type=int, default=4, help="tops per evaluation")
    p.add_argument("--torch-threads", type=int, default=1, help="torch CPU threads (the machine is shared)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--sweep", metavar="FILE", help="run the sweep in FILE on Ray Tune instead of one run")
    p.add_argument("--address", help="with --sweep: the Ray cluster's address (default: a local Ray)")
    p.add_argument("--max-concurrent", type=int, default=1, help="with --sweep: trials at a time (default 1)")
    return p


def train(cfg: dict, *, algo: str, n_timesteps: int, seed: int, log_folder: str, n_envs: int = 1,
          eval_freq: int = 10_000, eval_episodes: int = 4, torch_threads: int = 1, quiet: bool = True,
          command: str = "") -> dict:
    """Train one policy with config ``cfg`` into ``log_folder``; returns the evaluations' last and best returns."""
    env_id = cfg.get("env_id") or DEFAULT_ENV_ID[algo]
    if env_id not in envs.FALL_LINE_IDS:
        raise SystemExit(f"env_id must be one of {envs.FALL_LINE_IDS}, got {env_id!r}")
    if algo == "dqn" and env_id != envs.FALL_LINE_IDS[0]:
        raise SystemExit(f"DQN needs the discrete action space of {envs.FALL_LINE_IDS[0]}")
    hyper = copy.deepcopy(dict(cfg.get(algo) or {}))
    policy = hyper.pop("policy", "MlpPolicy")
    env_kwargs = env_kwargs_from(cfg)
    os.makedirs(log_folder, exist_ok=True)
    torch.set_num_threads(torch_threads)
    train_env = make_env(env_id, n_envs, seed, "dummy", env_kwargs)
    spec = FallLineTopEnv(**env_kwargs).top_spec
    validation = [random_top(np.random.default_rng(VALIDATION_SEED + k), spec)[0] for k in range(eval_episodes)]
    model = ALGOS[algo](policy, train_env, seed=seed, verbose=0, **hyper)
    evaluate = ValidationCallback(validation, env_id, env_kwargs, max(1, eval_freq // n_envs), log_folder)
    progress = ProgressCallback(bar=False, line_every=0 if quiet else max(1, n_timesteps // 10))
    resolved = {"algo": algo, "env_id": env_id, "env_kwargs": cfg.get("env_kwargs") or {},
                algo: {"policy": policy, **hyper}, "n_timesteps": n_timesteps, "seed": seed, "n_envs": n_envs,
                "eval_freq": eval_freq, "eval_episodes": eval_episodes, "validation_seed": VALIDATION_SEED,
                "versions": {"stable_baselines3": str(stable_baselines3.__version__), "torch": str(torch.__version__),
                             "gymnasium": str(gymnasium.__version__), "numpy": str(np.__version__)}}
    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=n_timesteps, callback=CallbackList([progress, evaluate]))
        buf = io.BytesIO()
        model.save(buf)
        resolved["train_s"] = round(time.perf_counter() - t0, 1)
        write_text_atomic(os.path.join(log_folder, "config.yaml"), yaml.safe_dump(resolved, sort_keys=True))
        write_text_atomic(os.path.join(log_folder, "command.txt"), command + "\n")
        write_bytes_atomic(os.path.join(log_folder, "model.zip"), buf.getvalue())
    finally:
        train_env.close()
    returns = [float(np.mean(r)) for r in evaluate.results] or [float("nan")]
    return {"last_return": returns[-1], "best_return": max(returns), "train_s": resolved["train_s"]}


def _set(cfg: dict, dotted: str, value) -> None:
    keys = dotted.split(".")
    node = cfg
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    node[keys[-1]] = value


def trial_config(base: dict, point: dict) -> dict:
    """``base`` with the sweep point's dotted keys set (``seed`` and ``algo`` kept at the top)."""
    cfg = copy.deepcopy(base)
    for k, v in point.items():
        _set(cfg, k, v)
    return cfg


def sweep(path: str, args) -> int:
    """The Ray Tune sweep of ``path`` (module docstring)."""
    try:
        import ray
        from ray import tune
    except ImportError:
        raise SystemExit("--sweep needs Ray: pip install 'nozzlepath[tune]'") from None
    spec = load_config(path)
    base, grid = spec.get("base") or {}, spec.get("grid") or {}
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        raise SystemExit(f"--sweep {path}: grid must map dotted keys to non-empty lists")
    n_timesteps = int(spec.get("n_timesteps", args.n_timesteps))
    folder = os.path.abspath(args.log_folder or fresh_log_folder(os.path.join(ROOT, "runs", "fall_line"), "sweep",
                                                                 0, time.localtime()))
    os.makedirs(folder, exist_ok=True)

    def trainable(point):
        cfg = trial_config(base, point)
        name = "-".join(f"{k.split('.')[-1]}{v}" for k, v in sorted(point.items()))
        out = train(cfg, algo=cfg.get("algo", "ppo"), n_timesteps=n_timesteps, seed=int(cfg.get("seed", 0)),
                    log_folder=os.path.join(folder, name), eval_freq=args.eval_freq, eval_episodes=args.eval_episodes,
                    command=f"sweep {path} trial {point}")
        return {**out, "folder": os.path.join(folder, name)}

    # the trials import this checkout's envs, nozzlepath and experiments/ (a cluster gets the checkout's files)
    runtime = {"env_vars": {"PYTHONPATH": os.pathsep.join((ROOT, HERE)), "OMP_NUM_THREADS": "1"}}
    if args.address:
        runtime = {"working_dir": ROOT, "excludes": ["runs/", ".git/", "docs/_build/"],
                   "env_vars": {"PYTHONPATH": os.pathsep.join((".", "experiments")), "OMP_NUM_THREADS": "1"}}
    ray.init(address=args.address, num_cpus=None if args.address else args.max_concurrent, include_dashboard=False,
             log_to_driver=False, runtime_env=runtime)
    try:
        tuner = tune.Tuner(tune.with_resources(trainable, {"cpu": 1}),
                           param_space={k: tune.grid_search(v) for k, v in grid.items()},
                           tune_config=tune.TuneConfig(metric="best_return", mode="max",
                                                       max_concurrent_trials=args.max_concurrent),
                           run_config=tune.RunConfig(storage_path=os.path.join(folder, "ray"), verbose=0))
        results = tuner.fit()
    finally:
        ray.shutdown()
    rows = []
    for r in results:
        if r.error is None:
            rows.append({**{k: r.config[k] for k in grid}, **{k: r.metrics[k] for k in
                                                              ("last_return", "best_return", "train_s", "folder")}})
    if not rows:
        raise SystemExit("every trial of the sweep failed")
    rows.sort(key=lambda r: -r["best_return"])
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(os.path.join(folder, "sweep.csv"), buf.getvalue())
    print(f"{len(rows)} trials; best: {rows[0]['folder']} (best evaluation return {rows[0]['best_return']:.3f})")
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.n_timesteps < 1 or args.n_envs < 1 or args.eval_freq < 1 or args.eval_episodes < 1:
        raise SystemExit("--n-timesteps, --n-envs, --eval-freq and --eval-episodes must be >= 1")
    if args.sweep:
        return sweep(args.sweep, args)
    config_path = args.config or os.path.join(HERE, "configs", f"fall_line_{args.algo}.yaml")
    cfg = load_config(config_path)
    folder = args.log_folder or fresh_log_folder(os.path.join(ROOT, "runs", "fall_line"), args.algo, args.seed,
                                                 time.localtime())
    print(f"run folder: {folder}", flush=True)
    command = "python " + " ".join(shlex.quote(a) for a in ["experiments/train_fall_line.py", *sys.argv[1:]]) \
        if argv is None else "train_fall_line.main(" + repr(list(argv)) + ")"
    out = train(cfg, algo=args.algo, n_timesteps=args.n_timesteps, seed=args.seed, log_folder=folder,
                n_envs=args.n_envs, eval_freq=args.eval_freq, eval_episodes=args.eval_episodes,
                torch_threads=args.torch_threads, quiet=args.quiet, command=command)
    print(f"wrote model.zip, best_model.zip, config.yaml and command.txt to {folder}: evaluation return last "
          f"{out['last_return']:.3f}, best {out['best_return']:.3f} ({out['train_s']:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
