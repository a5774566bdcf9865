# Robust-setting candidate B (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs):
# the shipped ferl_varied config (one-tick double stance) with episodes of 3,000 steps (30 s)
# instead of 1,000: the time limit stays a truncation (bootstrapped), so a policy meets the
# states of long runs that the 10-s episodes never reach.
case: ferl_varied
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  max_episode_steps: 3000
feedforward:
  double_stance_fraction: 0.0
