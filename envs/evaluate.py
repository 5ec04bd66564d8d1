"""Evaluate a saved step policy on the fall-line top against the greedy line search and the paper's rule, as printed.

    python -m envs.evaluate --policy MODEL.zip [--surfaces A.npy B.stl ...] [--json OUT.json] [--csv OUT.csv]

Every policy plans the whole top of each surface in ``nozzlepath/FallLineTop-v0`` (or its continuous variant, as
the policy's action space says) with the environment arguments the policy trained with (``env_kwargs`` of the
``config.yaml`` beside the model, when there is one). The finished top is written as G-code
(``nozzlepath.gcode.write``), simulated (``nozzlepath.sim.simulate``: interior RMS and p99 of ``|H - S|``) and timed
by the motion model (``nozzlepath.gcode.motion.estimate_gcode`` under the environment's limits: the top shell with
its travels). Policies:

* ``learned``: the saved SB3 policy, deterministic (PPO, SAC, DQN, A2C or TD3: the algorithm from ``config.yaml``,
  else the first that loads the file);
* ``greedy``: the greedy line search, the longest step within tol (``FallLineTopEnv.greedy_action``);
* ``rule``: the paper's rule as ``plan_top`` takes it (``FallLineTopEnv.rule_action``);
* ``shortest``: every step the shortest the action space asks for (the reference for what short steps alone do).

Per surface and policy: ``rms_mm``, ``p99_mm``, ``time_s``, ``steps`` (agent steps), ``points`` (NL-points
written), ``return`` and the Pareto position in (RMS, time) among the policies: ``dominates`` and
``dominated_by`` (policies no worse in both by more than ``--match`` relative and better in one) and
``pareto`` (dominated by none). ``summary`` compares learned with greedy: the share of surfaces where learned
dominates or matches greedy, and the means of RMS x time.

Without ``--surfaces`` the surfaces are seeded tops from ``TopSpec()`` drawn with seeds ``--seeds`` (default
``DEFAULT_SEEDS``, a stream no training or tuning run draws from: training seeds are < 100,000 and the
environment draws one top per reset from its own seed). Bad input (a missing or unreadable file, a bad seed
range, a policy whose spaces do not fit) is refused with a message naming the flag or file, exit 2, and no
output written.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import sys

import numpy as np

from nozzlepath.errors import NozzlePathError
from nozzlepath.fileio import write_text_atomic

DEFAULT_SEEDS = "1000000:1000020"
POLICIES = ("learned", "greedy", "rule", "shortest")
ALGO_NAMES = ("ppo", "sac", "dqn", "a2c", "td3")
CSV_FIELDS = ("surface", "policy", "rms_mm", "p99_mm", "time_s", "steps", "points", "return", "pareto")


class UsageError(Exception):
    """Bad command-line input: the message names the flag or file."""


def parse_seeds(text: str) -> list[int]:
    """'A:B' -> A..B-1, 'A,B,C' -> [A, B, C]; UsageError naming --seeds otherwise."""
    try:
        if ":" in text:
            a, b = (int(t) for t in text.split(":"))
            seeds = list(range(a, b))
        else:
            seeds = [int(t) for t in text.split(",")]
    except ValueError:
        raise UsageError(f"--seeds must be A:B or A,B,...: integers, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise UsageError(f"--seeds must name at least one seed >= 0, got {text!r}")
    return seeds


def read_config(model_path: str) -> dict:
    """The ``config.yaml`` beside ``model_path`` ({} without one)."""
    path = os.path.join(os.path.dirname(os.path.abspath(model_path)), "config.yaml")
    if not os.path.exists(path):
        return {}
    import yaml

    try:
        with open(path, encoding="utf-8") as fh:
            cfg = yaml.safe_load(fh) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise UsageError(f"--policy {model_path}: its config {path} cannot be read: {exc}") from None
    if not isinstance(cfg, dict):
        raise UsageError(f"--policy {model_path}: its config {path} is not a mapping")
    return cfg


def load_policy(model_path: str, cfg: dict):
    """The SB3 model in ``model_path`` (its algorithm from ``cfg['algo']``, else the first that loads it)."""
    if not os.path.isfile(model_path):
        raise UsageError(f"--policy {model_path}: no such file")
    try:
        import stable_baselines3 as sb3
    except ImportError:
        raise UsageError("--policy needs stable-baselines3: pip install 'nozzlepath[rl]'") from None
    names = [cfg["algo"]] if cfg.get("algo") in ALGO_NAMES else list(ALGO_NAMES)
    errors = []
    for name in names:
        try:
            return getattr(sb3, name.upper()).load(model_path, device="cpu")
        except Exception as exc:  # noqa: BLE001  (a file of another algorithm, or no SB3 zip at all)
            errors.append(f"{name}: {type(exc).__name__}")
    raise UsageError(f"--policy {model_path}: not a stable-baselines3 model ({', '.join(errors)})")


def env_kwargs_from(cfg: dict) -> dict:
    """FallLineTopEnv arguments from a training config's ``env_kwargs`` (``top_spec``, ``nozzle``, ``limits`` as
    mappings of their fields)."""
    from nozzlepath.cspace.nozzle import Nozzle
    from nozzlepath.gcode.printer import MotionLimits

    from .tops import TopSpec

    kwargs = dict(cfg.get("env_kwargs") or {})
    for name, cls in (("top_spec", TopSpec), ("nozzle", Nozzle), ("limits", MotionLimits)):
        if isinstance(kwargs.get(name), dict):
            kwargs[name] = cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in kwargs[name].items()})
    kwargs.pop("continuous", None)
    return kwargs


def surfaces_from(args) -> list[tuple[str, object]]:
    """(name, ZMap) of every surface to evaluate: the files of --surfaces, else the seeded tops of --seeds."""
    from nozzlepath.surface.load import load_surface

    from .tops import TopSpec, random_top

    if args.surfaces:
        out = []
        for path in args.surfaces:
            if not os.path.isfile(path):
                raise UsageError(f"--surfaces {path}: no such file")
            try:
                out.append((os.path.basename(path), load_surface(path, spacing_mm=args.spacing)))
            except NozzlePathError as exc:
                raise UsageError(f"--surfaces {path}: {exc}") from None
        return out
    spec = TopSpec()
    out = []
    for seed in parse_seeds(args.seeds):
        zmap, kind = random_top(np.random.default_rng(seed), spec)
        out.append((f"seed{seed}-{kind}", zmap))
    return out


def _dominates(a: dict, b: dict, rel: float) -> bool:
    """a no worse than b in RMS and time (within ``rel``) and better in one."""
    no_worse = a["rms_mm"] <= b["rms_mm"] * (1 + rel) and a["time_s"] <= b["time_s"] * (1 + rel)
    better = a["rms_mm"] < b["rms_mm"] * (1 - rel) or a["time_s"] < b["time_s"] * (1 - rel)
    return no_worse and better


def pareto_positions(results: dict, rel: float) -> None:
    """Add ``dominates``, ``dominated_by`` and ``pareto`` to each policy's result (in place)."""
    for name, r in results.items():
        r["dominates"] = sorted(o for o in results if o != name and _dominates(r, results[o], rel))
        r["dominated_by"] = sorted(o for o in results if o != name and _dominates(results[o], r, rel))
        r["pareto"] = not r["dominated_by"]


def run_policy(env, act) -> dict:
    """Plan the env's fixed surface with ``act(env, obs)``; the printed outcome of the written top."""
    from nozzlepath.gcode.motion import estimate_gcode
    from nozzlepath.gcode.read import parse_gcode
    from nozzlepath.gcode.write import gcode_text
    from nozzlepath.sim.simulate import simulate

    obs, _ = env.reset(seed=0, options={"surface_index": 0})
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, _, info = env.step(act(env, obs))
        total += reward
        steps += 1
        if terminated:
            break
    toolpath = env.toolpath()
    text = gcode_text(toolpath)
    interior = simulate(parse_gcode(text), env.nls.zmap).report["interior"]
    return {"rms_mm": interior["rms_mm"], "p99_mm": interior["p99_abs_mm"],
            "time_s": estimate_gcode(text, env.limits).total_s, "steps": steps,
            "points": int(sum(len(p.points) for p in toolpath.passes)), "return": total,
            "env_rms_mm": info["rms_mm"], "runs_time_s": info["time_s"]}


def evaluate(model, env_kwargs: dict, surfaces, rel: float) -> dict:
    """The JSON document (module docstring) for ``model`` on ``surfaces``."""
    from gymnasium import spaces

    from .fall_line_top import FallLineTopEnv

    continuous = isinstance(model.action_space, spaces.Box)
    probe = FallLineTopEnv(continuous=continuous, **env_kwargs)
    if model.observation_space.shape != probe.observation_space.shape or (
            model.action_space.shape != probe.action_space.shape):
        raise UsageError(f"--policy: its spaces (observation {model.observation_space.shape}, action "
                         f"{model.action_space}) do not fit FallLineTop's ({probe.observation_space.shape}, "
                         f"{probe.action_space})")
    shortest = probe.min_fraction if continuous else float(probe.step_fractions[0])
    acts = {
        "learned": lambda env, obs: model.predict(obs, deterministic=True)[0],
        "greedy": lambda env, obs: env.greedy_action(),
        "rule": lambda env, obs: env.rule_action(),
        "shortest": lambda env, obs: env.action_for_fraction(shortest),
    }
    out = []
    for name, zmap in surfaces:
        env = FallLineTopEnv(continuous=continuous, surfaces=[zmap], **env_kwargs)
        results = {p: run_policy(env, acts[p]) for p in POLICIES}
        pareto_positions(results, rel)
        out.append({"surface": name, "policies": results})
    learned = [s["policies"]["learned"] for s in out]
    greedy = [s["policies"]["greedy"] for s in out]
    wins = sum(ell["rms_mm"] <= g["rms_mm"] * (1 + rel) and ell["time_s"] <= g["time_s"] * (1 + rel)
               for ell, g in zip(learned, greedy, strict=True))
    product = {p: float(np.mean([s["policies"][p]["rms_mm"] * s["policies"][p]["time_s"] for s in out]))
               for p in POLICIES}
    summary = {
        "surfaces": len(out), "match_rel": rel, "continuous": continuous,
        "learned_dominates_or_matches_greedy": int(wins), "share": wins / len(out),
        "mean_rms_x_time_mm_s": product,
        "learned_vs_greedy_rms_x_time": 1.0 - product["learned"] / product["greedy"],
        "mean_rms_mm": {p: float(np.mean([s["policies"][p]["rms_mm"] for s in out])) for p in POLICIES},
        "mean_time_s": {p: float(np.mean([s["policies"][p]["time_s"] for s in out])) for p in POLICIES},
    }
    return {"surfaces": out, "summary": summary}


def csv_text(doc: dict) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=CSV_FIELDS, lineterminator="\n")
    writer.writeheader()
    for s in doc["surfaces"]:
        for name, r in s["policies"].items():
            writer.writerow({"surface": s["surface"], "policy": name, **{k: r[k] for k in CSV_FIELDS[2:]}})
    return buf.getvalue()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m envs.evaluate", description=__doc__.split("\n")[0])
    p.add_argument("--policy", required=True, help="saved SB3 model (.zip); config.yaml beside it gives env_kwargs")
    p.add_argument("--surfaces", nargs="+", metavar="FILE", help="surface files (.npy, .npz, .stl, ...); default: "
                   "seeded tops (--seeds)")
    p.add_argument("--seeds", default=DEFAULT_SEEDS, help=f"seeds of the default tops, A:B or A,B,... "
                   f"(default {DEFAULT_SEEDS})")
    p.add_argument("--spacing", type=float, default=0.1, help="grid spacing (mm) of Z-maps and meshes (default 0.1)")
    p.add_argument("--match", type=float, default=0.001, help="relative tolerance of 'matches' (default 0.001)")
    p.add_argument("--json", metavar="OUT", help="write the results as JSON here")
    p.add_argument("--csv", metavar="OUT", help="write one row per surface and policy here")
    return p


def _check_out(flag: str, path: str | None) -> None:
    if path is not None and not os.path.isdir(os.path.dirname(os.path.abspath(path))):
        raise UsageError(f"{flag} {path}: its folder does not exist")


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if not (args.spacing > 0 and np.isfinite(args.spacing)):
            raise UsageError(f"--spacing must be a number > 0 (mm), got {args.spacing}")
        if not (0 <= args.match < 1):
            raise UsageError(f"--match must be in [0, 1), got {args.match}")
        _check_out("--json", args.json)
        _check_out("--csv", args.csv)
        if not args.surfaces:
            parse_seeds(args.seeds)
        cfg = read_config(args.policy)
        model = load_policy(args.policy, cfg)
        try:
            env_kwargs = env_kwargs_from(cfg)
        except (TypeError, NozzlePathError) as exc:
            raise UsageError(f"--policy {args.policy}: its config's env_kwargs are not FallLineTop's: {exc}") from None
        doc = evaluate(model, env_kwargs, surfaces_from(args), args.match)
    except UsageError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(doc, indent=1)
    if args.json:
        write_text_atomic(args.json, text + "\n")
    if args.csv:
        write_text_atomic(args.csv, csv_text(doc))
    s = doc["summary"]
    print(f"{s['surfaces']} surfaces: learned dominates or matches greedy on {s['learned_dominates_or_matches_greedy']}"
          f" ({100 * s['share']:.0f} %), mean RMS x time {100 * s['learned_vs_greedy_rms_x_time']:+.1f} % against "
          "greedy (positive: better)")
    for name in POLICIES:
        print(f"  {name:9} mean RMS {1000 * s['mean_rms_mm'][name]:.3f} um, mean time {s['mean_time_s'][name]:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
