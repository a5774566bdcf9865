# Robust-setting candidate A (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs):
# the shipped ferl_varied config (one-tick double stance) with domain randomization —
# every link's mass ± 10 %, the torso's ± 10 % on top, and in 30 % of the episodes a horizontal
# push of up to 150 N for 0.1 s (≤ 15 N·s) at a random time between 1 and 8 s.
case: ferl_varied
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
feedforward:
  double_stance_fraction: 0.0
randomization:
  mass: 0.1
  torso_mass: 0.1
  push_probability: 0.3
  push_force: 150.0
  push_duration: 0.1
  push_window: [1.0, 8.0]
