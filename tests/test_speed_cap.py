"""analysis/speed_cap.py: candidate L's check beside its rule (speed against the cap)."""

import numpy as np
import pytest
from conftest import analysis_script


def test_the_spread_reads_the_window_after_the_start():
    sc = analysis_script("speed_cap")
    dt = 0.01
    t = dt * np.arange(1, 1001)  # a tick's speed at (k + 1) dt
    vx = 4.0 + 0.25 * np.sqrt(2) * np.sin(2 * np.pi * t / 0.35)  # 20 strides
    vx[:299] = 0.0  # the start from rest: ticks before t = 3 s, left out
    r = sc.spread(vx, dt)
    assert r["mean"] == pytest.approx(4.0, abs=1e-3)
    assert r["sd"] == pytest.approx(0.25, abs=1e-3)  # a sine's sd: amplitude / √2
    assert r["p5"] < 3.7 < 4.3 < r["p95"]
    with pytest.raises(ValueError, match="no speeds after"):
        sc.spread(vx[:200], dt)


def test_each_policy_reads_its_cap_from_its_shipped_config():
    sc = analysis_script("speed_cap")
    names = sc.policies()
    assert "ferl_varied_v2_ds0_s0_8M" in names and "ferl_fixed_v2_s1_8M" in names
    assert sc.trained_cap("ferl_varied_v2_ds0_s0_8M") == 0.0
    table = sc.table({"a_8M": {"cap": 4.0, "episode": 0, "mean": 4.1, "sd": 0.2, "p5": 3.8,
                               "p95": 4.4},
                      "b_8M": {"cap": 0.0, "episode": None}})
    assert "| a_8M | 4 m/s | 0 | 4.10 m/s, 0.20 | 3.80–4.40 |" in table
    assert "| b_8M | none (the paper's) | every one of the first 5 fell | | |" in table
