# DQN (off-policy) on the fall-line top's discrete step ladder (nozzlepath/FallLineTop-v0).
env_id: nozzlepath/FallLineTop-v0
env_kwargs: {}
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
