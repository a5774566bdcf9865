# Robust-setting candidate K (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-24 before its runs): the shipped ferl_varied config (one-tick double stance)
# trained across foot–ground frictions: the 16 training envs' soles meet the ground at
# μ 0.5, 0.6, 0.7, 0.85, 1.0, 1.2, 1.5 and 1.8 in turn (2 envs each), the model's own 1.0
# among them. The policy file keeps the nominal plant (μ 1.0), where it is judged; the
# judge's friction variants (×0.6, ×1.5) are then inside the training range, not a transfer.
# Why: issue 25 names friction with masses and pushes, and A randomized only those two; the
# lower friction is the one variant the kept ramp's seed 1 misses the goal under (block
# `robust`), and the worst of every v2 8 M policy but a few (block `sim-to-sim`).
case: ferl_varied
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  frictions: [0.5, 0.6, 0.7, 0.85, 1.0, 1.2, 1.5, 1.8]
feedforward:
  double_stance_fraction: 0.0
