# Robust-setting candidate B for ferl_fixed (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# its ferl_fixed plan written 2026-12-17 before its runs): the shipped ferl_fixed config (the
# paper's 0.25 T_step double stance) with episodes of 3,000 steps (30 s) instead of 1,000; the
# time limit stays a truncation (bootstrapped), so the policy meets the states of long runs.
# Screened only if the paper setting, trained in the mended physics, misses the goal's falls.
case: ferl_fixed
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  max_episode_steps: 3000
