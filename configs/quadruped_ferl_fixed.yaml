# The quadruped (models/robots/quadruped.yaml: model, trot feedforward, joint scales) in the
# ferl_fixed case, with the PPO of the paper's Table 1 (every key not given here is TrainConfig's
# default, which is Table 1). `ferl train --config configs/quadruped_ferl_fixed.yaml --seed N`
case: ferl_fixed
max_steps: 8.0e6
env:
  robot: quadruped
