# Robust-setting candidate M for ferl_fixed (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-24 before its runs): the shipped ferl_fixed config (the paper's 0.25 T_step
# double stance) with the action noise annealed (0.333 until 4 M steps, log-linear to 0.1 at
# 8 M); why, in configs/ferl_varied_robust_noise.yaml.
case: ferl_fixed
max_steps: 8.0e6
hyperparameters:
  action_std_final: 0.1
  action_std_decay_start: 4000000
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
