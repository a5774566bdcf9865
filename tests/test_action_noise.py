"""analysis/action_noise.py: the policies' falls with their training's noise (its table)."""

from conftest import analysis_script


def test_the_std_falls_back_to_the_configs_and_the_table_reads_the_cache(tmp_path, monkeypatch):
    an = analysis_script("action_noise")
    monkeypatch.setattr(an, "ROOT", tmp_path)  # no runs/: no checkpoint to read
    std, source = an.training_std("ferl_varied_v2_ds0_s0_8M")
    assert std == 0.333 and source == "initial (its config)"
    assert 800 < an.training_length("ferl_varied_v2_ds0_s0_8M") <= 1000  # its curves' last row
    table = an.table({"p_8M": {"episodes": 60, "std": 0.333, "std_source": "initial (its "
                               "config)", "deterministic": [0, 1000.0],
                               "stochastic": [14, 913.7], "training_length": 918.8}})
    assert "| p_8M | 0.333; initial (its config) | 0 of 60 (0–6 %), 1000 | 14 of 60 (14–35 %), " \
           "914 | 919 |" in table
