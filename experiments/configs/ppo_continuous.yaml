# PPO on the continuous step (nozzlepath/StepLengthContinuous-v0, Box(-1, 1)).
env_id: nozzlepath/StepLengthContinuous-v0
env_kwargs: {}
ppo:
  policy: MlpPolicy
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.9
  gae_lambda: 0.9
  learning_rate: 0.001
  ent_coef: 0.0
  policy_kwargs:
    net_arch: [64, 64]
