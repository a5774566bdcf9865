# Robust-setting combination D + L (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-25 before L's seed 1 was judged and before any of its own runs): the shipped
# ferl_varied config (one-tick double stance) with both D's T_step ramp
# (configs/ferl_varied_robust_ramp.yaml, kept by the two-seed screening) and L's speed cap in
# the reward (configs/ferl_varied_robust_capped.yaml; a deviation from the paper's reward, in
# training only). Trained only once L is kept too, as L's registration promised: the plan
# combines the changes that each lower falls without changing the gait class.
case: ferl_varied
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  t_step_ramp: 2.0
  speed_cap: 4.0
feedforward:
  double_stance_fraction: 0.0
