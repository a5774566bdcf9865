# PPO for the ferl_varied case, the paper's Table 1 (ML-Agents keys). `ferl train --config configs/ferl_varied.yaml`
case: ferl_varied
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
  # ±0.3 rad feedback on every joint: smaller than the feedforward's swing (0.4 hip, 0.8 knee),
  # so the policy corrects the stepping instead of cancelling it (docs/results.md)
  joint_scale: [0.3, 0.3, 0.3, 0.3]
feedforward:
  # Each double stance one control tick ("ds0", ferl_drake.resources.POLICY_SETTINGS): the
  # feedforward's stance as long as its swing (duty factor 0.5, not a walk's 0.6). With the
  # default 0.25 the 8 M policies landed twice a stance and skipped; with 0 they run, on
  # seeds 0 and 1 (docs/stance_bounce.md). Runs from this config ship as ferl_varied_v2_ds0_s<N>.
  double_stance_fraction: 0.0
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
  keep_every: 2457600  # also never pruned (the claims' milestones always are: checkpoint.milestone_steps)
