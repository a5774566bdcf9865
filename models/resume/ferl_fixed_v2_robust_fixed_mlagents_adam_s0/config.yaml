case: ferl_fixed
max_steps: 8000000
seed: 0
hyperparameters:
  batch_size: 2048
  buffer_size: 20480
  learning_rate: 0.0003
  learning_rate_schedule: linear
  beta: 0.005
  epsilon: 0.2
  lambd: 0.95
  num_epoch: 3
  gamma: 0.99
  mirror_loss: 0.0
  action_std_final: 0.0
  action_std_decay_start: 4000000
  ppo_loss: ml-agents
  beta_schedule: linear
  epsilon_schedule: linear
  adam_eps: 1.0e-08
  max_grad_norm: 0.0
network_settings:
  normalize: true
  hidden_units: 512
  num_layers: 3
  activation: silu
  clip_obs: 5.0
  init_action_std: 0.333
env:
  init_noise: 0.01
  max_episode_steps: 1000
  contact_info: false
  joint_scale:
  - 0.3
  - 0.3
  - 0.3
  - 0.3
  model: ranger_max_v2
  robot: ''
  t_step_ramp: 0.0
  plant_step: 0.01
  plant_steps: []
  frictions: []
  first_lift: left
  unit_quaternion: true
  speed_cap: 0.0
feedforward:
  theta_down:
  - 0.15
  - 0.3
  - 0.15
  theta_up:
  - 0.55
  - 1.1
  - 0.55
  double_stance_fraction: 0.25
randomization:
  mass: 0.0
  torso_mass: 0.0
  push_probability: 0.0
  push_force: 0.0
  push_duration: 0.1
  push_window:
  - 1.0
  - 8.0
starts:
  rollouts: []
  probability: 0.0
  after: 2.5
runtime:
  n_envs: 16
  env_processes: 2
  torch_threads: 2
  fast_path: true
  precision: fp32
  sync_steps: 64
  checkpoint_interval: 409600
  keep_checkpoints: 3
  keep_every: 2457600
