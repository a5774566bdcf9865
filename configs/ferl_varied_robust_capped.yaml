# Robust-setting candidate L (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-24 before its runs): the shipped ferl_varied config (one-tick double stance)
# with the reward's v_x counted up to 4.0 m/s, about the ds0 peers' steady speed (seeds 0 and
# 1: 4.14 and 3.79 m/s): r = 1 − 0.05(|pitch| + |roll| + |yaw|) + min(v_x, 4.0). A deviation
# from the paper's reward (Eq. 2), in training only. Why: under the uncapped v_x every extra
# m/s pays, so a policy may buy speed with a fall hazard (the discount's arithmetic in E's
# registration); at the cap the speed term's gradient is the share of ticks still below it
# (about a fifth for a runner at 4.2 m/s, whose v_x swings ± 0.25 m/s in a stride), so
# staying up weighs more, and a gait whose speed swings earns less than a steady one.
case: ferl_varied
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  speed_cap: 4.0
feedforward:
  double_stance_fraction: 0.0
