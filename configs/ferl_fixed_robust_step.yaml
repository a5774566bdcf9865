# Robust-setting candidate G for ferl_fixed (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-22 before its runs): the shipped ferl_fixed config (the paper's 0.25 T_step
# double stance) with the plant stepped at 0.0025 s, four plant steps per 0.01-s control tick.
# A deviation from the paper's "fixed timestep of 0.01 s"; why, in
# configs/ferl_varied_robust_step.yaml and docs/falls.md#the-plant-step.
case: ferl_fixed
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  plant_step: 0.0025
