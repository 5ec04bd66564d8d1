# Ray Tune sweep over the fall-line step policies (experiments/train_fall_line.py --sweep THIS). Every
# combination of the grid is one trial; dotted keys set the base config's entries.
n_timesteps: 60000
base:
  algo: ppo
  env_id: nozzlepath/FallLineTop-v0
  env_kwargs: {}
  ppo:
    policy: MlpPolicy
    n_steps: 1024
    batch_size: 256
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    learning_rate: 0.0003
    ent_coef: 0.01
    policy_kwargs:
      net_arch: [64, 64]
grid:
  seed: [0, 1]
  ppo.learning_rate: [0.0003, 0.001]
  ppo.gamma: [0.95, 0.99]
