# Robust-setting candidate D (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs):
# the shipped ferl_varied config (one-tick double stance) with the commanded T_step blended
# from the fixed 0.4 s period to the policy's over each episode's first 2 s
# (ActionScale.t_step_ramp): the start from rest, where the runners' early falls begin
# (docs/falls.md), is stepped at the standing rhythm while the policy speeds up.
case: ferl_varied
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  t_step_ramp: 2.0
feedforward:
  double_stance_fraction: 0.0
