# Robust-setting candidate I (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-23 before its runs): the shipped ferl_varied config (one-tick double stance)
# trained across plant steps: the 16 training envs step their plants at 0.01, 0.005 and
# 0.0025 s in turn (6, 5 and 5 envs), the control period, the observation and the policy's
# rate the paper's. The policy is judged in the paper's 0.01-s plant (env.plant_step, the
# file's), so the judge's plant is the paper's; training in finer plants beside it is a
# deviation from the paper's "a fixed timestep of 0.01 s". Why: G, trained at 0.0025 s alone,
# does not fall there but falls in every episode of a 0.005-s plant and in most under the
# other contact solvers (block `robust`): what a policy learns holds in the plant it met.
case: ferl_varied
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  plant_steps: [0.01, 0.005, 0.0025]
feedforward:
  double_stance_fraction: 0.0
