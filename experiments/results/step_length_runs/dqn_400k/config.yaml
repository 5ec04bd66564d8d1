algo: dqn
args:
  algo: dqn
  config: null
  env_id: null
  eval_episodes: 3
  eval_freq: 50000
  log_folder: experiments/results/step_length_runs/dqn_400k
  n_envs: 1
  n_timesteps: 400000
  no_tensorboard: false
  quiet: true
  seed: 0
  torch_threads: 1
  vec: null
config_file: experiments/configs/dqn.yaml
dqn:
  batch_size: 128
  buffer_size: 50000
  exploration_final_eps: 0.02
  exploration_fraction: 0.3
  gamma: 0.9
  learning_rate: 0.0005
  learning_starts: 1000
  policy: MlpPolicy
  policy_kwargs:
    net_arch:
    - 64
    - 64
  target_update_interval: 1000
  train_freq: 4
env_id: nozzlepath/StepLength-v0
env_kwargs: {}
env_resolved:
  angle_deg: 0.0
  continuous: false
  excess_clip_tol: 10.0
  lambda_max_mm: 2.0
  line_check: samples
  lookahead_fractions:
  - 0.0625
  - 0.125
  - 0.25
  - 0.375
  - 0.5
  - 0.625
  - 0.75
  - 0.875
  - 1.0
  - 1.25
  min_fraction: 0.0625
  n_passes: null
  nozzle:
    aperture_mm: 0.4
    block_height_mm: null
    block_offset_mm:
    - 0.0
    - 0.0
    block_size_mm: null
    body_diameter_mm: null
    cone_height_mm: 2.0
    filament_diameter_mm: 1.75
    half_angle_deg: 40.0
    tip_diameter_mm: 0.0
  render_mode: null
  sample_spacing_mm: null
  step_fractions:
  - 0.0625
  - 0.125
  - 0.25
  - 0.375
  - 0.5
  - 0.625
  - 0.75
  - 0.875
  - 1.0
  surface_spec:
    base_height_mm: 5.0
    curvature_per_mm:
    - 0.005
    - 0.25
    feature_size_mm:
    - 1.5
    - 6.0
    kinds:
    - bump
    - wave
    - ridge
    max_slope_deg: 35.0
    n_features:
    - 2
    - 6
    size_mm: 16.0
    spacing_mm: 0.1
  surfaces: null
  tol_mm: 0.01
  w_excess: 0.5
  w_point: 0.5
  w_progress: 1.0
  w_violation: 2.0
  width_mm: 0.45
max_episode_steps: 2000
versions:
  gymnasium: 1.4.0
  numpy: 2.4.6
  stable_baselines3: 2.9.2
  torch: 2.13.0+cpu
