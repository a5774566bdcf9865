# Robust-setting candidate F (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-18 before its run): the shipped ferl_varied config (one-tick double stance)
# whose PPO updates learn from each sample and its mirror image (the legs swapped, the
# feedforward half a cycle on; training/fast.py). Robot and feedforward are their own
# mirror images (tests/test_symmetry.py), so a policy need not be: the falling runners rock
# the torso once per stride, forward over the right lift and back over the left, and fall
# mostly in the right lift (docs/falls.md); the one that does not rock hardly falls.
case: ferl_varied
max_steps: 8.0e6
hyperparameters:
  mirror_augmentation: true
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
feedforward:
  double_stance_fraction: 0.0
