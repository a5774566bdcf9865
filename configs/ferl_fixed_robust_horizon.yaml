# Robust-setting candidate E for ferl_fixed (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-18 before its run): the shipped ferl_fixed config (the paper's 0.25 T_step
# double stance) with the discount 0.995 instead of Table 1's 0.99: a 2-s horizon at 100
# control steps a second (legged_gym's 0.99 at 50 Hz) instead of 1 s, so that the mid-run
# pitch runaways that end its episodes (docs/falls.md) weigh in the decisions that start them.
case: ferl_fixed
max_steps: 8.0e6
hyperparameters:
  gamma: 0.995
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
