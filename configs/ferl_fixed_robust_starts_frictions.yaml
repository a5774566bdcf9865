# Robust-setting combination C+K for ferl_fixed (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# written 2026-12-24 before its runs and before ferl_fixed's K seed 1 was judged): the shipped
# ferl_fixed config (the paper's 0.25 T_step double stance) with C's starts (half of the
# episodes start on the paper seeds' recorded gaits, configs/ferl_fixed_robust_starts.yaml)
# and K's frictions (μ 0.5 … 1.8 dealt over the 16 envs, configs/ferl_fixed_robust_frictions.yaml),
# nothing else. C acts on the states the policy meets mid-run, K on the plant, so neither is
# meant to undo the other. Judged in the nominal plant (μ 1.0) from rest. Trained only if the
# screening keeps K on ferl_fixed (C is kept there).
case: ferl_fixed
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
  frictions: [0.5, 0.6, 0.7, 0.85, 1.0, 1.2, 1.5, 1.8]
starts:
  rollouts:
    - models/starts/ferl_fixed_v2_s0_8M.npz
    - models/starts/ferl_fixed_v2_s1_8M.npz
    - models/starts/ferl_fixed_v2_s2_8M.npz
  probability: 0.5
  after: 2.5
