# PPO on the discrete step ladder (nozzlepath/StepLength-v0). env_kwargs are StepLengthEnv arguments.
env_id: nozzlepath/StepLength-v0
env_kwargs: {}
ppo:
  policy: MlpPolicy
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.9
  gae_lambda: 0.9
  learning_rate: 0.001
  ent_coef: 0.005
  policy_kwargs:
    net_arch: [64, 64]
