# Robust-setting candidate F (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-18 before its run; its method changed the same day, before any run counts):
# the shipped ferl_varied config (one-tick double stance) whose PPO loss has Yu, Turk & Liu's
# (2018) symmetry term, weight 4 (theirs): the squared distance between the policy's action
# mean and the mirror of its mean on the mirrored observation (legs swapped, the feedforward
# half a cycle on; training/fast.py). Robot and feedforward are their own mirror images
# (tests/test_symmetry.py), so a policy need not be otherwise: the falling runners rock the
# torso once per stride, forward over the right lift and back over the left, and fall
# mostly in the right lift (docs/falls.md); the one that does not rock hardly falls.
# (The first method, augmenting each update with the rollout's mirror image, diverged at
# 1.37 M steps: docs/results.md#status.)
case: ferl_varied
max_steps: 8.0e6
hyperparameters:
  mirror_loss: 4.0
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
feedforward:
  double_stance_fraction: 0.0
