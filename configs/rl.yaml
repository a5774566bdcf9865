# PPO for the rl case, the paper's Table 1 (ML-Agents keys). `ferl train --config configs/rl.yaml`
case: rl
max_steps: 8.0e6
seed: 0
hyperparameters:
  batch_size: 2048
  buffer_size: 20480
  learning_rate: 3.0e-4
  learning_rate_schedule: linear
  beta: 0.005
  epsilon: 0.2
  lambd: 0.95
  num_epoch: 3
  gamma: 0.99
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
  # the targets are these offsets alone (no feedforward): enough range for any useful posture
  joint_scale: [0.3, 1.0, 1.0, 0.6]
runtime:
  n_envs: 16
  env_processes: 2
  torch_threads: 2
  # The fast path (ferl_drake/training/fast.py, docs/PERFORMANCE.md#training-throughput):
  # env workers infer the actor and sync with the trainer every 64 steps. fp32: bf16 (a 2.4x
  # faster update) learned less, in three v1 runs and over three v2 seeds (its 2.46 M
  # policies fall in 94-100 % of episodes, fp32's in 20-74 %). fast_path: false is SB3's own
  # PPO loop.
  fast_path: true
  precision: fp32
  sync_steps: 64
  checkpoint_interval: 409600
  keep_checkpoints: 3
  keep_every: 1228800  # also never pruned (the claims' milestones always are: checkpoint.milestone_steps)
