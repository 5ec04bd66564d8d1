# Ray Tune sweep over the fall-line step policies (experiments/train_fall_line.py --sweep THIS): every
# combination of the grid is one trial; dotted keys set the base config's entries. PPO and DQN (off-policy)
# on the discrete ladder of nozzlepath/FallLineTop-v0, two seeds each; the same sections as
# fall_line_ppo.yaml and fall_line_dqn.yaml.
n_timesteps: 40000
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
  dqn:
    policy: MlpPolicy
    learning_rate: 0.0005
    buffer_size: 50000
    learning_starts: 1000
    batch_size: 128
    gamma: 0.99
    train_freq: 4
    target_update_interval: 1000
    exploration_fraction: 0.3
    exploration_final_eps: 0.02
    policy_kwargs:
      net_arch: [64, 64]
grid:
  algo: [ppo, dqn]
  seed: [0, 1]
