# Robust-setting candidate N for ferl_fixed (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-25 before its runs): the shipped ferl_fixed config (the paper's 0.25 T_step
# double stance) trained with ML-Agents' PPO loss and schedules, the paper's trainer (its 8
# action dimensions: the entropy bonus an eighth of SB3's); why, in
# configs/ferl_varied_robust_mlagents.yaml.
# Corrected 2026-12-25, twenty-fourth session (docs/training.md): at the rollout's policy
# ML-Agents' surrogate is averaged over the dimensions as its bonus is, so the bonus weighs
# as SB3's does against the policy gradient; the whole actor gradient is SB3's / D.
case: ferl_fixed
max_steps: 8.0e6
hyperparameters:
  ppo_loss: ml-agents
  beta_schedule: linear
  epsilon_schedule: linear
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
