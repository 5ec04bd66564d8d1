algo: ppo
env_id: nozzlepath/FallLineTop-v0
env_kwargs:
  w_rms: 100.0
  w_time: 10.0
eval_episodes: 4
eval_freq: 10000
n_envs: 1
n_timesteps: 100000
ppo:
  batch_size: 256
  ent_coef: 0.01
  gae_lambda: 0.95
  gamma: 0.9
  learning_rate: 0.0003
  n_epochs: 10
  n_steps: 1024
  policy: MlpPolicy
  policy_kwargs:
    net_arch:
    - 64
    - 64
seed: 0
train_s: 941.9
validation_seed: 500000
versions:
  gymnasium: 1.4.0
  numpy: 2.4.6
  stable_baselines3: 2.9.2
  torch: 2.13.0+cpu
