# Robust-setting candidate J (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-24 before its runs): the shipped ferl_varied config (one-tick double stance)
# with each training episode starting with the left or the right lift at random (from its
# seed; env.first_lift), where the paper's and every run so far start with the left. Why: the
# runners' rock is their policy's, not the start's, and the runners that fall least from the
# usual start fall in nearly every episode started with the right lift (docs/falls.md, block
# first-lift): what they learned of the start holds for the one start they met. The judge's
# episodes still start with the left lift.
case: ferl_varied
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  first_lift: random
feedforward:
  double_stance_fraction: 0.0
