"""python -m envs.evaluate and experiments/train_fall_line.py: a tiny policy trained here, evaluated, bad input."""

import builtins
import importlib.util
import json
import os

import numpy as np
import pytest

from envs import evaluate
from envs.tops import TopSpec, random_top

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TINY_CONFIG = """env_id: nozzlepath/FallLineTop-v0
env_kwargs:
  top_spec:
    size_mm: 4.0
ppo:
  policy: MlpPolicy
  n_steps: 64
  batch_size: 32
  n_epochs: 1
  policy_kwargs:
    net_arch: [8]
"""


def _train_script():
    spec = importlib.util.spec_from_file_location("train_fall_line",
                                                  os.path.join(REPO, "experiments", "train_fall_line.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def tiny_policy(tmp_path_factory):
    """A PPO policy trained for 128 steps on 4 mm tops, with its config.yaml."""
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    folder = tmp_path_factory.mktemp("policy")
    config = folder / "tiny.yaml"
    config.write_text(TINY_CONFIG)
    train = _train_script()
    assert train.main(["--config", str(config), "--n-timesteps", "128", "--eval-freq", "64", "--eval-episodes", "1",
                       "--log-folder", str(folder / "run"), "--quiet"]) == 0
    for name in ("model.zip", "best_model.zip", "config.yaml", "command.txt", "evaluations.npz"):
        assert (folder / "run" / name).exists()
    return folder / "run" / "model.zip"


@pytest.fixture(scope="module")
def tiny_surface(tmp_path_factory):
    zmap, _ = random_top(np.random.default_rng(5), TopSpec(size_mm=4.0, kinds=("smooth",)))
    path = tmp_path_factory.mktemp("surface") / "tiny.npy"
    np.save(path, zmap.z)
    return path


def test_evaluate_writes_the_documented_json_and_csv(tiny_policy, tiny_surface, tmp_path, capsys):
    out, table = tmp_path / "eval.json", tmp_path / "eval.csv"
    rc = evaluate.main(["--policy", str(tiny_policy), "--surfaces", str(tiny_surface), "--json", str(out),
                        "--csv", str(table)])
    assert rc == 0
    doc = json.loads(out.read_text())
    assert [s["surface"] for s in doc["surfaces"]] == ["tiny.npy"]
    policies = doc["surfaces"][0]["policies"]
    assert set(policies) == set(evaluate.POLICIES) and {"learned", "greedy", "rule"} <= set(policies)
    for r in policies.values():
        assert {"rms_mm", "p99_mm", "time_s", "steps", "pareto", "dominates", "dominated_by"} <= set(r)
        assert 0 < r["rms_mm"] <= r["p99_mm"] and r["time_s"] > 0 and r["steps"] > 0
        assert r["env_rms_mm"] == pytest.approx(r["rms_mm"], rel=1e-3)  # the env's RMS is the simulator's
        for other in r["dominates"]:
            assert r["rms_mm"] <= policies[other]["rms_mm"] * 1.001 and r["time_s"] <= policies[other]["time_s"] * 1.001
    assert any(r["pareto"] for r in policies.values())
    assert doc["summary"]["surfaces"] == 1 and 0 <= doc["summary"]["share"] <= 1
    assert len(table.read_text().splitlines()) == 1 + len(evaluate.POLICIES)
    assert "learned dominates or matches greedy" in capsys.readouterr().out


def test_evaluate_defaults_to_seeded_unseen_tops(tiny_policy, tmp_path):
    out = tmp_path / "eval.json"
    assert evaluate.main(["--policy", str(tiny_policy), "--seeds", "1000000", "--json", str(out)]) == 0
    (surface,) = json.loads(out.read_text())["surfaces"]
    assert surface["surface"].startswith("seed1000000-")
    assert evaluate.parse_seeds(evaluate.DEFAULT_SEEDS) == list(range(1_000_000, 1_000_020))


@pytest.mark.parametrize(("args", "match"), [
    (["--policy", "missing.zip"], "--policy missing.zip: no such file"),
    (["--surfaces", "missing.stl"], "--surfaces missing.stl: no such file"),
    (["--seeds", "a:b"], "--seeds"),
    (["--seeds", "5:5"], "--seeds"),
    (["--json", "no/such/folder/out.json"], "--json no/such/folder/out.json"),
    (["--csv", "no/such/folder/out.csv"], "--csv"),
    (["--spacing", "-1"], "--spacing"),
    (["--match", "2"], "--match"),
])
def test_evaluate_refuses_bad_input_naming_the_flag(args, match, tiny_policy, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["--policy", str(tiny_policy), "--json", str(tmp_path / "out.json"), *args]
    assert evaluate.main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
    assert not (tmp_path / "out.json").exists()


def test_evaluate_refuses_a_file_that_is_no_policy_or_no_surface(tmp_path, tiny_policy, capsys):
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip")
    assert evaluate.main(["--policy", str(junk), "--json", str(tmp_path / "o.json")]) == 2
    assert f"--policy {junk}: not a stable-baselines3 model" in capsys.readouterr().err
    bad = tmp_path / "bad.npy"
    bad.write_bytes(b"\x93NUMPY garbage")
    argv = ["--policy", str(tiny_policy), "--surfaces", str(bad), "--json", str(tmp_path / "o.json")]
    assert evaluate.main(argv) == 2
    assert f"--surfaces {bad}" in capsys.readouterr().err
    assert not (tmp_path / "o.json").exists()


def test_evaluate_refuses_a_policy_of_other_spaces(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import PPO

    path = tmp_path / "cartpole.zip"
    PPO("MlpPolicy", gym.make("CartPole-v1"), n_steps=32, batch_size=32, policy_kwargs={"net_arch": [4]}).save(path)
    assert evaluate.main(["--policy", str(path), "--seeds", "1000000"]) == 2
    assert "do not fit FallLineTop" in capsys.readouterr().err


def test_missing_policy_flag_is_argparse_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        evaluate.main([])
    assert exc.value.code == 2 and "--policy" in capsys.readouterr().err


def test_sweep_points_set_dotted_keys_and_need_ray(monkeypatch, tmp_path):
    pytest.importorskip("stable_baselines3")
    train = _train_script()
    cfg = train.trial_config({"algo": "ppo", "ppo": {"gamma": 0.9}}, {"ppo.learning_rate": 0.001, "seed": 3})
    assert cfg == {"algo": "ppo", "seed": 3, "ppo": {"gamma": 0.9, "learning_rate": 0.001}}
    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("base: {}\ngrid: {seed: [0]}\n")
    with pytest.raises(SystemExit, match=r"nozzlepath\[tune\]"):
        train.main(["--sweep", str(sweep)])


def test_module_entry_point_refuses_a_missing_policy(tmp_path):
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": REPO}
    r = subprocess.run([sys.executable, "-m", "envs.evaluate", "--policy", "nope.zip", "--json", "o.json"],
                       cwd=tmp_path, env=env, capture_output=True, text=True)
    assert r.returncode == 2 and "--policy nope.zip: no such file" in r.stderr and not (tmp_path / "o.json").exists()


def test_the_committed_best_model_evaluates(tiny_surface, tmp_path):
    """experiments/results/fall_line/best_model.zip runs in a clone: its config.yaml beside it, a tiny surface."""
    pytest.importorskip("stable_baselines3")
    model = os.path.join(REPO, "experiments", "results", "fall_line", "best_model.zip")
    out = tmp_path / "eval.json"
    assert evaluate.main(["--policy", model, "--surfaces", str(tiny_surface), "--json", str(out)]) == 0
    learned = json.loads(out.read_text())["surfaces"][0]["policies"]["learned"]
    assert learned["rms_mm"] > 0 and learned["steps"] > 0
