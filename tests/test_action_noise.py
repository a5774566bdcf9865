"""analysis/action_noise.py: the policies' falls with their training's noise (its table)."""

import numpy as np
from conftest import analysis_script


def test_the_std_is_the_one_training_acted_with_and_the_table_reads_the_cache(tmp_path,
                                                                              monkeypatch):
    """training_std's order: the policy file's record, the run's checkpoint (none here), the
    config's annealed schedule at the file's steps, the config's initial std."""
    from ferl_drake import manifest
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.training.config import load_config, save_config

    an = analysis_script("action_noise")
    name = "ferl_varied_v2_ds0_s0_8M"
    pf = PolicyFile.load(manifest.fetch(name))
    monkeypatch.setattr(an, "ROOT", tmp_path)  # no runs/: no checkpoint to read
    assert "action_std" not in pf.meta  # exported before the record
    std, source = an.training_std(name, pf)
    assert std == 0.333 and source == "initial (its config)"
    assert 800 < an.training_length(name) <= 1000  # its curves' last row
    # an annealed run's config gives its std at the file's steps (the schedule is set, not
    # learned): here halfway down in log from 0.333 to 0.1
    config = load_config(an.POLICIES / "ferl_varied_v2_ds0_s0.config.yaml").replace(**{
        "hyperparameters.action_std_final": 0.1,
        "hyperparameters.action_std_decay_start": 4_000_000})
    monkeypatch.setattr(an, "POLICIES", tmp_path)
    save_config(config, tmp_path / "ferl_varied_v2_ds0_s0.config.yaml")
    pf.meta["timesteps"] = 6_000_000
    std, source = an.training_std(name, pf)
    assert abs(std - np.sqrt(0.333 * 0.1)) < 1e-12
    assert source == "annealed (its config's schedule)"
    pf.meta["action_std"] = [0.2] * pf.act_dim  # the record, first of all
    std, source = an.training_std(name, pf)
    np.testing.assert_array_equal(std, np.full(pf.act_dim, 0.2))
    assert source == "recorded (its policy file)"
    table = an.table({"p_8M": {"episodes": 60, "std": 0.333, "std_source": "initial (its "
                               "config)", "deterministic": [0, 1000.0],
                               "stochastic": [14, 913.7], "training_length": 918.8}})
    assert "| p_8M | 0.333; initial (its config) | 0 of 60 (0–6 %), 1000 | 14 of 60 (14–35 %), " \
           "914 | — | 919 |" in table  # measured before the third way
    table = an.table({"p_8M": {"episodes": 60, "std": 0.1, "std_source": "s",
                               "deterministic": [18, 953.0], "stochastic": [7, 969.0],
                               "small": [7, 969.0], "training_length": 972.0}})
    assert "| 7 of 60 (6–22 %), 969 | 7 of 60 (6–22 %), 969 | 972 |" in table


def test_the_shipped_annealed_policies_join_the_fixed_list(monkeypatch):
    """Each shipped 8 M policy of candidate M is measured (its check beside the rule), its
    2.4 M milestone and every other setting's policies not."""
    from types import SimpleNamespace

    from ferl_drake import manifest

    an = analysis_script("action_noise")
    shipped = ["ferl_varied_v2_robust_noise_s0_2.4M", "ferl_varied_v2_robust_noise_s0_8M",
               "ferl_fixed_v2_robust_fixed_noise_s1_8M", "ferl_varied_v2_robust_long_s1_8M",
               "ferl_varied_v2_ds0_s0_8M"]
    monkeypatch.setattr(manifest, "current", lambda: [SimpleNamespace(name=n) for n in shipped])
    assert an.policy_names() == an.POLICY_NAMES + ["ferl_fixed_v2_robust_fixed_noise_s1_8M",
                                                   "ferl_varied_v2_robust_noise_s0_8M"]


def test_the_third_way_is_measured_alone_where_the_two_are_cached(tmp_path, monkeypatch):
    """measure keeps a policy's cached deterministic and training-noise ways (same episodes)
    and runs only the small noise; without a cache it runs all three."""
    import json

    an = analysis_script("action_noise")
    calls = []
    monkeypatch.setattr(an, "episodes", lambda env, pf, net, std, stochastic: calls.append(
        (float(np.mean(std)), stochastic)) or (len(calls), 900.0))
    monkeypatch.setattr(an, "CACHE", tmp_path / "action_noise.json")
    name = "ferl_varied_v2_ds0_s0_8M"
    old = {"episodes": an.EPISODES, "std": 0.333, "std_source": "s", "deterministic": [0, 1e3],
           "stochastic": [14, 913.7], "training_length": 918.8}
    an.CACHE.write_text(json.dumps({name: old}))
    assert an.measure(name) == {**old, "small": [1, 900.0]}
    assert calls == [(an.SMALL_STD, True)]
    an.CACHE.unlink()
    calls.clear()
    fresh = an.measure(name)
    assert calls == [(0.333, False), (0.333, True), (an.SMALL_STD, True)]
    assert (fresh["deterministic"], fresh["stochastic"], fresh["small"]) == (
        [1, 900.0], [2, 900.0], [3, 900.0])


def test_the_figure_draws_each_way_a_policy_has(tmp_path):
    an = analysis_script("action_noise")
    two = {"episodes": 60, "std": 0.333, "std_source": "s", "deterministic": [0, 1e3],
           "stochastic": [14, 913.7], "training_length": 918.8}
    an.figure({"a_8M": two, "b_8M": {**two, "small": [3, 990.0]}}, tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
