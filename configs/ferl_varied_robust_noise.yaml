# Robust-setting candidate M (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-24 before its runs): the shipped ferl_varied config (one-tick double stance)
# with the action noise annealed: the std fixed at its initial 0.333 (action units) until
# 4 M steps, then falling log-linearly to 0.1 at 8 M, where Table 1's run learns it and it
# stays near 0.333 to the end. Why (docs/falls.md#the-action-noise-what-training-sees-2026-12-24):
# under that noise every runner falls in a large share of its training episodes whatever its
# judged (deterministic) policy does, so the falls training learns from are the noise's, and
# it cannot see, nor mend, the falls of the policy that is judged.
case: ferl_varied
max_steps: 8.0e6
hyperparameters:
  action_std_final: 0.1
  action_std_decay_start: 4000000
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
feedforward:
  double_stance_fraction: 0.0
