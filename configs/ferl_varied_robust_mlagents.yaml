# Robust-setting candidate N (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-25 before its runs): the shipped ferl_varied config (one-tick double stance)
# trained with ML-Agents' PPO loss and schedules, the paper's trainer, where every run before
# trained with SB3's: each action dimension's importance ratio clipped on its own, the entropy
# bonus on the entropy averaged over the 9 dimensions (SB3 sums them: 9 times the weight), and
# beta decayed linearly from 0.005 to 1e-5 and epsilon from 0.2 to 0.1 at 8 M steps (ML-Agents'
# defaults beta_schedule and epsilon_schedule: linear, which Table 1 does not override). Why
# (docs/training.md#where-this-differs-from-ml-agents-and-why): the entropy bonus SB3 applies
# holds the learned action noise near its initial 0.333 to 8 M (docs/falls.md, block
# `action-bounds`), and with that noise every runner falls in a large share of its training
# episodes whatever its judged mean does (block `action-noise`); under the paper's trainer the
# bonus is a ninth as strong and fades, so the noise is free to fall as PPO learns it.
# Corrected 2026-12-25, twenty-fourth session (docs/training.md): at the rollout's policy
# ML-Agents' surrogate is averaged over the dimensions as its bonus is, so the bonus weighs
# as SB3's does against the policy gradient; the whole actor gradient is SB3's / D.
case: ferl_varied
max_steps: 8.0e6
hyperparameters:
  ppo_loss: ml-agents
  beta_schedule: linear
  epsilon_schedule: linear
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
feedforward:
  double_stance_fraction: 0.0
