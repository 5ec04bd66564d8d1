"""
Learning curves of the step-length agents
=========================================

The committed training runs under ``experiments/results/step_length_runs/`` (PPO and DQN on
``StepLength-v0``, PPO on ``StepLengthContinuous-v0``; see :doc:`../learning` for the commands) each hold
``evaluations.npz``, written by stable-baselines3's ``EvalCallback`` during training: at every evaluation, the
return of each deterministic episode on held-out surfaces. This script only reads and plots them; it trains
nothing (training PPO for 150,000 steps takes minutes; ``experiments/train_step_length.py --n-timesteps 10000``
is the one-minute variant).
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import nozzlepath

RUNS = Path(nozzlepath.__file__).resolve().parents[1] / "experiments" / "results" / "step_length_runs"

# %%
# Each run's evaluations: ``timesteps`` (n,), ``results`` (n, episodes) returns.
curves = {}
for run in sorted(RUNS.iterdir()):
    data = np.load(run / "evaluations.npz")
    curves[run.name] = (data["timesteps"], data["results"])
    print(f"{run.name}: {len(data['timesteps'])} evaluations up to {data['timesteps'][-1]} steps, "
          f"mean return {data['results'][0].mean():.1f} -> {data['results'][-1].mean():.1f}")

# %%
# Mean return over the evaluation episodes (the band: their lowest and highest) against the training steps.
fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
for name, (steps, returns) in curves.items():
    line, = ax.plot(steps, returns.mean(axis=1), marker="o", label=name)
    ax.fill_between(steps, returns.min(axis=1), returns.max(axis=1), color=line.get_color(), alpha=0.15)
ax.set(xlabel="training steps", ylabel="evaluation return", title="step-length agents: learning curves")
ax.legend()
plt.show()
