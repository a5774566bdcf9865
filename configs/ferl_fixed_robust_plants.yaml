# Robust-setting candidate I for ferl_fixed (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-23 before its runs): the shipped ferl_fixed config (the paper's 0.25 T_step
# double stance) trained across plant steps (0.01, 0.005 and 0.0025 s dealt over the 16
# envs), judged in the paper's 0.01-s plant. A deviation from the paper's "fixed timestep of
# 0.01 s" in training; why, in configs/ferl_varied_robust_plants.yaml.
case: ferl_fixed
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  plant_steps: [0.01, 0.005, 0.0025]
