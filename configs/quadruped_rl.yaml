# The quadruped (models/robots/quadruped.yaml: model, trot feedforward, joint scales) in the
# rl case, with the PPO of the paper's Table 1 (every key not given here is TrainConfig's
# default, which is Table 1). `ferl train --config configs/quadruped_rl.yaml --seed N`
case: rl
max_steps: 8.0e6
env:
  robot: quadruped
