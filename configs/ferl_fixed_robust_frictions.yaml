# Robust-setting candidate K for ferl_fixed (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-24 before its runs): the shipped ferl_fixed config (the paper's 0.25 T_step
# double stance) trained across foot–ground frictions (μ 0.5 … 1.8 dealt over the 16 envs),
# judged in the nominal plant (μ 1.0); why, in configs/ferl_varied_robust_frictions.yaml.
case: ferl_fixed
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  frictions: [0.5, 0.6, 0.7, 0.85, 1.0, 1.2, 1.5, 1.8]
