# Robust-setting candidate E (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-18 before its run): the shipped ferl_varied config (one-tick double stance)
# with the discount 0.995 instead of Table 1's 0.99. At 100 control steps a second, 0.99
# looks about 1 s ahead (1 / (1 - gamma) steps); the falls are forward pitch runaways that
# build for half a second or more mid-run (docs/falls.md), so a fall weighs little in the
# decisions that start it. 0.995 looks 2 s ahead, legged_gym's horizon (0.99 at 50 Hz).
case: ferl_varied
max_steps: 8.0e6
hyperparameters:
  gamma: 0.995
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
feedforward:
  double_stance_fraction: 0.0
