# Robust-setting candidate C (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs):
# the shipped ferl_varied config (one-tick double stance) with half of the episodes starting
# at a state drawn from the recorded gaits of the three shipped ds0 runners (30 s each, mended
# physics, their first 2.5 s left out; made by python analysis/record_starts.py), the rest
# from rest. Paths are relative to the repository root, where `ferl train` runs.
case: ferl_varied
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
feedforward:
  double_stance_fraction: 0.0
starts:
  rollouts:
    - models/starts/ferl_varied_v2_ds0_s0_8M.npz
    - models/starts/ferl_varied_v2_ds0_s1_8M.npz
    - models/starts/ferl_varied_v2_ds0_s2_8M.npz
  probability: 0.5
  after: 2.5
