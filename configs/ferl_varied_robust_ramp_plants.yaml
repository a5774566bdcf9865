# Robust-setting combination D + I (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-24 before its runs): the shipped ferl_varied config (one-tick double stance)
# with both D's T_step ramp (configs/ferl_varied_robust_ramp.yaml, kept by the two-seed
# screening) and I's training across plant steps (configs/ferl_varied_robust_plants.yaml),
# judged in the paper's 0.01-s plant that the policy file names. Trained only once I is kept
# too: the plan combines the changes that each lower falls without changing the gait class.
case: ferl_varied
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  t_step_ramp: 2.0
  plant_steps: [0.01, 0.005, 0.0025]
feedforward:
  double_stance_fraction: 0.0
