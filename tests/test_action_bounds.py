"""analysis/action_bounds.py: the share of the training noise the action bounds let through."""

import numpy as np
import pytest
from conftest import analysis_script


def test_the_noise_let_through_is_the_clipped_gaussians():
    """let_through against a Monte Carlo of SB3's sampling (the mean plus noise, clipped):
    all of it far inside the bounds, half at a bound, almost none well past one, the same
    either side."""
    ab = analysis_script("action_bounds")
    rng = np.random.default_rng(0)
    means = np.array([0.0, 0.9, 1.0, 1.2, 1.76, -1.5, -0.95])
    for std in (0.1, 0.333):
        eps = rng.normal(0.0, std, 400_000)
        sampled = [np.mean(np.abs(np.clip(m + eps, -1, 1) - np.clip(m, -1, 1))) / np.mean(
            np.abs(eps)) for m in means]
        np.testing.assert_allclose(ab.let_through(means, std), sampled, atol=4e-3)
    assert ab.let_through(np.array([1.0]), 0.333)[0] == pytest.approx(0.5, abs=1e-9)
    assert ab.let_through(np.array([0.0]), 0.01)[0] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(ab.let_through(np.array([1.3, -1.3]), 0.2),
                               ab.let_through(np.array([-1.3, 1.3]), 0.2))
    assert ab.let_through(np.array([5.0]), 0.333)[0] < 1e-9


def test_the_table_reads_the_cache():
    ab = analysis_script("action_bounds")
    part = {"past": 0.123, "p99": 1.914, "let_through": 0.811}
    table = ab.table({"p_8M": {"episodes": 10, "steps": 10000, "std": 0.333,
                               "std_source": "recorded (its policy file)", "joints": part},
                      "q_8M": {"episodes": 10, "steps": 9000, "std": 0.1,
                               "std_source": "recorded (its policy file)", "joints": part,
                               "t_step": part}})
    assert "| p_8M | 0.333 (recorded (its policy file)) | 12.3 % | 1.91 | 81 % | — | — | — |" \
        in table
    assert "| q_8M | 0.100 (recorded (its policy file)) | 12.3 % | 1.91 | 81 % | 12.3 % | " \
           "1.91 | 81 % |" in table
