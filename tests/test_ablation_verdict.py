"""The ablation's verdict, by the criteria written before its runs, on synthetic cells."""

import pytest
from conftest import analysis_script


@pytest.fixture(scope="module")
def et():
    return analysis_script("evaluation_table")


def cells(et, gaits: dict):
    """results and names for cells given as {(period, ds): [main gait per seed]}."""
    results, names = {}, {}
    for key, per_seed in gaits.items():
        case, group = et.ABLATION[key]
        for seed, gait in enumerate(per_seed):
            name = f"{case}_{group.replace(' ', '_')}_s{seed}_8M"
            names[name] = {"case": case, "group": group, "milestone": "8M", "seed": seed}
            results[f"{name}|nominal"] = {"gait_share": {gait: 1.0}, "steady_vx": 3.0,
                                          "fall_rate": 0.1, "t_step_percentiles": [0.3] * 5}
    return results, names


def verdict(et, gaits):
    return et.ablation_table(*cells(et, gaits)).split("Verdict: ")[1]


def test_cells_decide_once_two_seeds_agree(et):
    base = {("fixed", "0.25 T_step"): ["skip"] * 3, ("varied", "one tick"): ["run"] * 3}
    both = {**base, **{("fixed", "one tick"): ["skip", "skip"],
                         ("varied", "0.25 T_step"): ["skip", "skip"]}}
    assert verdict(et, both).startswith("**both are needed**")
    assert "decided before every cell has 3 seeds" in verdict(et, both)
    one_each = {**base, **{("fixed", "one tick"): ["skip", "run"],
                             ("varied", "0.25 T_step"): ["skip", "skip"]}}
    assert verdict(et, one_each).startswith("**open**")  # its third seed decides
    period = {**base, **{("fixed", "one tick"): ["skip", "skip", "run"],
                           ("varied", "0.25 T_step"): ["run", "skip", "run"]}}
    assert verdict(et, period).startswith("**the paper's explanation (the period) holds**")
    assert "decided before" not in verdict(et, period)
    ds = {**base, **{("fixed", "one tick"): ["run", "run"],
                       ("varied", "0.25 T_step"): ["skip", "skip", "skip"]}}
    assert verdict(et, ds).startswith("**the double stance explains the run**")
