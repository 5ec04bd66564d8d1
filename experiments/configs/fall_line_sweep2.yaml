# Second Ray Tune sweep (after fall_line_sweep.yaml's, which left PPO at greedy's validation return and DQN
# between greedy and the best constant step): the same agents with the reward scaled by 100 (w_rms 100 per um,
# w_time 10 per s: the same ranking of tops, per-step rewards of about 0.3 instead of 0.003), a shorter horizon
# (gamma 0.9: each step is charged for its own bead) and 100k steps.
n_timesteps: 100000
base:
  algo: ppo
  env_id: nozzlepath/FallLineTop-v0
  env_kwargs: {w_rms: 100.0, w_time: 10.0}
  ppo:
    policy: MlpPolicy
    n_steps: 1024
    batch_size: 256
    n_epochs: 10
    gamma: 0.9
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
    gamma: 0.9
    train_freq: 4
    target_update_interval: 1000
    exploration_fraction: 0.3
    exploration_final_eps: 0.02
    policy_kwargs:
      net_arch: [64, 64]
grid:
  algo: [ppo, dqn]
  seed: [0]
