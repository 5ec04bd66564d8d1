# PPO on the fall-line top's discrete step ladder (nozzlepath/FallLineTop-v0). env_kwargs are FallLineTopEnv
# arguments (the defaults: quality preset tol 0.003 mm, w_rms 1 per um of RMS, w_time 0.1 per s, 8 mm seeded tops).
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
