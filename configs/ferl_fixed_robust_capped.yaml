# Robust-setting candidate L for ferl_fixed (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-24 before its runs): the shipped ferl_fixed config (the paper's 0.25 T_step
# double stance) with the reward's v_x counted up to 2.5 m/s, about the paper seeds' steady
# speed (seeds 0 and 1: 2.43 and 2.59 m/s); why, in configs/ferl_varied_robust_capped.yaml.
case: ferl_fixed
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  speed_cap: 2.5
