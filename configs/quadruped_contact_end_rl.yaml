# The quadruped whose torso's contact with the ground ends an episode
# (models/robots/quadruped_contact_end.yaml, legged_gym's termination), in the rl case with the
# PPO of the paper's Table 1: configs/quadruped_rl.yaml but for env.robot, the RL run without
# the chest crawl the paper's fall rule lets through (docs/evaluation.md, the quadruped's claims).
# `ferl train --config configs/quadruped_contact_end_rl.yaml --seed N --out
# runs/quadruped_contact_end_rl_sN`, shipped as quadruped_contact_end_rl_sN.
case: rl
max_steps: 8.0e6
env:
  robot: quadruped_contact_end
