# Robust-setting candidate C for ferl_fixed (docs/evaluation.md#the-robust-setting-criteria-written-2026-12-16-before-its-runs,
# its ferl_fixed plan written 2026-12-17 before its runs: B first, then C): the shipped
# ferl_fixed config (the paper's 0.25 T_step double stance) with half of the episodes starting
# at a state drawn from the recorded gaits of the paper setting's three seeds trained mended
# (30 s each, their first 2.5 s and the second before a fall left out; made by python
# analysis/record_starts.py --case ferl_fixed), the rest from rest. ferl_fixed's falls come
# mid-run, 5-10 s into an episode (docs/falls.md): starting at speed shows the policy more of
# the states its falls start from. Paths are relative to the repository root.
case: ferl_fixed
max_steps: 8.0e6
env:
  joint_scale: [0.3, 0.3, 0.3, 0.3]
starts:
  rollouts:
    - models/starts/ferl_fixed_v2_s0_8M.npz
    - models/starts/ferl_fixed_v2_s1_8M.npz
    - models/starts/ferl_fixed_v2_s2_8M.npz
  probability: 0.5
  after: 2.5
