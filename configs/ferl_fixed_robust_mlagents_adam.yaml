# Robust-setting candidate O for ferl_fixed (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-25, twenty-fourth session, before its runs): candidate N for ferl_fixed
# with ML-Agents' optimizer too (Adam's eps 1e-8, no gradient-norm clip); why, in
# configs/ferl_varied_robust_mlagents_adam.yaml.
case: ferl_fixed
max_steps: 8.0e6
hyperparameters:
  ppo_loss: ml-agents
  beta_schedule: linear
  epsilon_schedule: linear
  adam_eps: 1.0e-8
  max_grad_norm: 0.0
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
