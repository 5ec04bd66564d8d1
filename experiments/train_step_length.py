"""Train a step-length policy with stable-baselines3 (PPO, or DQN on the discrete ladder).

    python experiments/train_step_length.py --algo ppo --n-timesteps 100000 --seed 0 --n-envs 2 \
        [--log-folder FOLDER]

Without ``--log-folder`` each run gets a fresh folder, ``runs/step_length/<algo>-seed<seed>-<date>-<time>``
(git-ignored; printed at the start), so a run never writes over another's or over the committed results.

Hyperparameters and environment arguments come from a YAML file (``--config``, default
``experiments/configs/<algo>.yaml``): top-level ``env_id`` and ``env_kwargs`` (the
``StepLengthEnv`` arguments; ``surface_spec`` and ``nozzle`` as mappings of their fields) and a
section named after the algorithm with the SB3 constructor arguments. The run's folder gets,
together once training has finished (an interrupted run leaves none of them), ``model.zip``
(the final model), ``config.yaml`` (the exact resolved config, the arguments and the library
versions) and ``command.txt`` (the command line); and, written as training goes,
``evaluations.npz`` (EvalCallback's returns on a separately seeded, Monitor-wrapped
environment) and TensorBoard logs under ``runs/`` (git-ignored) when tensorboard is installed.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import inspect
import io
import os
import shlex
import sys
import time
import warnings

import numpy as np
import yaml
from tqdm import tqdm

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import gymnasium  # noqa: E402
import stable_baselines3  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import DQN, PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv  # noqa: E402

import envs  # noqa: E402  (registers the environments)
from envs.step_length import StepLengthEnv  # noqa: E402
from envs.surfaces import SurfaceSpec  # noqa: E402
from nozzlepath.cspace.nozzle import Nozzle  # noqa: E402
from nozzlepath.fileio import write_bytes_atomic, write_text_atomic  # noqa: E402

ALGOS = {"ppo": PPO, "dqn": DQN}
DEFAULT_ENV_ID = {"ppo": "nozzlepath/StepLength-v0", "dqn": "nozzlepath/StepLength-v0"}
EVAL_SEED_OFFSET = 10_000  # the evaluation env's seed: training seed + this


def fresh_log_folder(base: str, algo: str, seed: int, now: time.struct_time) -> str:
    """A folder under ``base`` that does not exist yet: ``<algo>-seed<seed>-<YYYYmmdd-HHMMSS>``, then ``-2``, ..."""
    stem = os.path.join(base, f"{algo}-seed{seed}-{time.strftime('%Y%m%d-%H%M%S', now)}")
    folder, k = stem, 1
    while os.path.exists(folder):
        k += 1
        folder = f"{stem}-{k}"
    return folder


class ProgressCallback(BaseCallback):
    """Progress over the environment steps: a tqdm bar on stderr when it is a terminal, else one line on stdout
    every ``line_every`` steps (steps done, share, elapsed time, steps/s), so a log or CI shows the run moving."""

    def __init__(self, *, bar: bool, line_every: int):
        super().__init__()
        self.bar_on, self.line_every = bar, line_every

    def _on_training_start(self) -> None:
        self.total = self.locals["total_timesteps"]
        self.done, self.next_line, self.t0 = 0, self.line_every, time.perf_counter()
        self.bar = tqdm(total=self.total, unit="step", disable=not self.bar_on, file=sys.stderr)

    def _on_step(self) -> bool:
        n = self.training_env.num_envs
        self.done += n
        self.bar.update(n)
        if not self.bar_on and self.line_every and self.done >= self.next_line:
            while self.next_line <= self.done:
                self.next_line += self.line_every
            elapsed = time.perf_counter() - self.t0
            print(f"step {self.done}/{self.total} ({100 * self.done / self.total:.0f} %), {elapsed:.0f} s, "
                  f"{self.done / max(elapsed, 1e-9):.0f} steps/s", flush=True)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--algo", choices=sorted(ALGOS), default="ppo")
    p.add_argument("--config", help="YAML config (default experiments/configs/<algo>.yaml)")
    p.add_argument("--env-id", help="override the config's env_id (DQN needs the discrete StepLength-v0)")
    p.add_argument("--n-timesteps", type=int, default=100_000, help="environment steps to train for")
    p.add_argument("--seed", type=int, default=0, help="seed of the training envs, the model and torch")
    p.add_argument("--n-envs", type=int, default=1, help="parallel training environments")
    p.add_argument("--vec", choices=("dummy", "subproc"), default=None,
                   help="vector env (default: subproc when --n-envs > 1)")
    p.add_argument("--log-folder", help="output folder of this run (default: a fresh one under runs/step_length/)")
    p.add_argument("--eval-freq", type=int, default=10_000, help="evaluate every this many steps (all envs)")
    p.add_argument("--eval-episodes", type=int, default=3, help="episodes per evaluation")
    p.add_argument("--torch-threads", type=int, default=1, help="torch CPU threads (the machine is shared)")
    p.add_argument("--no-tensorboard", action="store_true", help="do not write TensorBoard logs")
    p.add_argument("--quiet", action="store_true", help="no progress bar or progress lines")
    p.add_argument("--progress-every", type=int, default=None, metavar="STEPS",
                   help="when stderr is not a terminal, print a progress line every STEPS steps "
                   "(default: a tenth of --n-timesteps; 0: none)")
    return p


def load_config(path: str) -> dict:
    with open(path, encoding="utf-8") as fh:
        cfg = yaml.safe_load(fh) or {}
    if not isinstance(cfg, dict):
        raise SystemExit(f"config {path} must be a mapping")
    return cfg


#: StepLengthEnv arguments that a config gives as mappings of their dataclass's fields.
DATACLASS_ARGS = {"surface_spec": SurfaceSpec, "nozzle": Nozzle}


def env_kwargs_from_config(raw: dict | None) -> dict:
    """StepLengthEnv keyword arguments from the config's plain YAML values (``DATACLASS_ARGS`` as mappings)."""
    kwargs = dict(raw or {})
    for name, cls in DATACLASS_ARGS.items():
        if isinstance(kwargs.get(name), dict):
            fields = {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs[name].items()}
            kwargs[name] = cls(**fields)
    return kwargs


def _plain(value):
    """YAML-safe form of an env argument (dataclasses as mappings, tuples and arrays as lists)."""
    if dataclasses.is_dataclass(value):
        return _plain(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list, np.ndarray)):
        return [_plain(v) for v in value]
    return value


def resolved_env_kwargs(env_id: str, env_kwargs: dict) -> dict:
    """Every StepLengthEnv argument as this run uses it: the registration's, the config's, the defaults."""
    spec = gymnasium.spec(env_id)
    params = inspect.signature(StepLengthEnv.__init__).parameters
    values = {k: p.default for k, p in params.items() if p.default is not inspect.Parameter.empty}
    values.update(spec.kwargs)
    values.update(env_kwargs)
    if values.get("surface_spec") is None:
        values["surface_spec"] = SurfaceSpec()
    if values.get("nozzle") is None:
        values["nozzle"] = Nozzle()
    return {k: _plain(v) for k, v in sorted(values.items())}


def make_env(env_id: str, n_envs: int, seed: int, vec: str, env_kwargs: dict):
    """SB3 vector env; the ``envs:`` prefix makes gymnasium import the package in fresh subprocesses."""
    cls = SubprocVecEnv if vec == "subproc" else DummyVecEnv
    return make_vec_env(f"envs:{env_id}", n_envs=n_envs, seed=seed, vec_env_cls=cls, env_kwargs=env_kwargs)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.n_timesteps < 1 or args.n_envs < 1 or args.eval_freq < 1 or args.eval_episodes < 1:
        raise SystemExit("--n-timesteps, --n-envs, --eval-freq and --eval-episodes must be >= 1")
    if args.progress_every is not None and args.progress_every < 0:
        raise SystemExit("--progress-every must be >= 0")
    config_path = args.config or os.path.join(HERE, "configs", f"{args.algo}.yaml")
    cfg = load_config(config_path)
    env_id = args.env_id or cfg.get("env_id") or DEFAULT_ENV_ID[args.algo]
    if env_id not in envs.ENV_IDS:
        raise SystemExit(f"--env-id must be one of {envs.ENV_IDS}, got {env_id!r}")
    if args.algo == "dqn" and env_id != envs.ENV_IDS[0]:
        raise SystemExit(f"DQN needs the discrete action space of {envs.ENV_IDS[0]}")
    hyper = dict(cfg.get(args.algo) or {})
    policy = hyper.pop("policy", "MlpPolicy")
    env_kwargs = env_kwargs_from_config(cfg.get("env_kwargs"))
    vec = args.vec or ("subproc" if args.n_envs > 1 else "dummy")
    if args.log_folder is None:
        args.log_folder = fresh_log_folder(os.path.join(ROOT, "runs", "step_length"), args.algo, args.seed,
                                           time.localtime())
    os.makedirs(args.log_folder, exist_ok=True)
    print(f"run folder: {args.log_folder}", flush=True)

    torch.set_num_threads(args.torch_threads)
    train_env = make_env(env_id, args.n_envs, args.seed, vec, env_kwargs)
    eval_env = make_env(env_id, 1, args.seed + EVAL_SEED_OFFSET, "dummy", env_kwargs)
    tensorboard = None
    if not args.no_tensorboard and importlib.util.find_spec("tensorboard") is not None:
        tensorboard = os.path.join(args.log_folder, "runs")  # git-ignored
    model = ALGOS[args.algo](policy, train_env, seed=args.seed, verbose=0, tensorboard_log=tensorboard, **hyper)
    resolved = {
        "algo": args.algo,
        "env_id": env_id,
        "env_kwargs": cfg.get("env_kwargs") or {},
        "env_resolved": resolved_env_kwargs(env_id, env_kwargs),
        "max_episode_steps": gymnasium.spec(env_id).max_episode_steps,
        args.algo: {"policy": policy, **hyper},
        "args": vars(args),
        "config_file": os.path.relpath(config_path, ROOT),
        "versions": {
            "stable_baselines3": str(stable_baselines3.__version__),
            "torch": str(torch.__version__),
            "gymnasium": str(gymnasium.__version__),
            "numpy": str(np.__version__),
        },
    }
    evaluate = EvalCallback(
        eval_env,
        n_eval_episodes=args.eval_episodes,
        eval_freq=max(1, args.eval_freq // args.n_envs),
        log_path=args.log_folder,
        deterministic=True,
        verbose=0,
    )
    # The evaluation env is a DummyVecEnv also when training runs in subprocesses; SB3 warns about that.
    warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")
    every = max(1, args.n_timesteps // 10) if args.progress_every is None else args.progress_every
    progress = ProgressCallback(bar=not args.quiet and sys.stderr.isatty(), line_every=0 if args.quiet else every)
    try:
        model.learn(total_timesteps=args.n_timesteps, callback=CallbackList([progress, evaluate]))
        buf = io.BytesIO()
        model.save(buf)
        # The run's files together, once it has finished: an interrupted run leaves none of them.
        command = "python " + " ".join(shlex.quote(a) for a in ["experiments/train_step_length.py", *sys.argv[1:]]) \
            if argv is None else "train_step_length.main(" + repr(list(argv)) + ")"
        write_text_atomic(os.path.join(args.log_folder, "config.yaml"), yaml.safe_dump(resolved, sort_keys=True))
        write_text_atomic(os.path.join(args.log_folder, "command.txt"), command + "\n")
        write_bytes_atomic(os.path.join(args.log_folder, "model.zip"), buf.getvalue())
        print(f"wrote model.zip, config.yaml and command.txt to {args.log_folder}", flush=True)
    finally:
        train_env.close()
        eval_env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
