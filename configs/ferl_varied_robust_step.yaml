# Robust-setting candidate G (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-22 before its runs): the shipped ferl_varied config (one-tick double stance)
# with the plant stepped at 0.0025 s, four plant steps per 0.01-s control tick (the control
# period, the observation and the policy's rate stay the paper's). A deviation: the paper
# simulates at "a fixed timestep of 0.01 s". Why: the shipped runners fall far less when only
# their plant's step is made finer (docs/falls.md#the-plant-step), so part of what they
# learned at 0.01 s is to live with the coarse contact solve, and part of their falls are its
# artifacts; trained in the finer plant, a policy has neither. 0.0025 rather than 0.005 so
# that the sim-to-sim variant "0.005 s plant step" stays a change (a coarser plant) for it.
case: ferl_varied
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  plant_step: 0.0025
feedforward:
  double_stance_fraction: 0.0
