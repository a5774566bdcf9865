# Robust-setting candidate O (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-25, twenty-fourth session, before its runs): candidate N, the paper's
# trainer, with ML-Agents' optimizer too: Adam's eps at torch's 1e-8 and no gradient-norm
# clip (ML-Agents' TorchPPOOptimizer), where N kept SB3's eps 1e-5 and clip 0.5. Why
# (docs/training.md, Adam's eps and the 1/D step): ML-Agents' loss gives the actor 1/D of
# SB3's gradient, and under SB3's eps the actor's hidden layers step like SGD, so N's runner
# seed 0 stepped its actor several times less far and learned about a third as fast as its
# peers; under ML-Agents' own Adam the 1/D does not reach the step.
case: ferl_varied
max_steps: 8.0e6
hyperparameters:
  ppo_loss: ml-agents
  beta_schedule: linear
  epsilon_schedule: linear
  adam_eps: 1.0e-8
  max_grad_norm: 0.0
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
feedforward:
  double_stance_fraction: 0.0
