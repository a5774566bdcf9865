"""analysis/policy_sensitivity.py: the Jacobian it measures and the block's rank correlations."""

import numpy as np
import pytest
import torch
from conftest import analysis_script


def test_the_jacobian_is_the_networks_derivative():
    """Against central differences of a silu MLP like the policies' (float64)."""
    m = analysis_script("policy_sensitivity")
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(5, 16), torch.nn.SiLU(),
                              torch.nn.Linear(16, 3)).double()
    x = np.random.default_rng(0).normal(size=(4, 5))
    J = m.jacobians(net, x)
    assert J.shape == (4, 3, 5)
    h = 1e-6
    for i in range(4):
        for j in range(5):
            e = np.zeros(5)
            e[j] = h
            with torch.no_grad():
                d = (net(torch.from_numpy(x[i] + e)[None]) -
                     net(torch.from_numpy(x[i] - e)[None]))[0].numpy() / (2 * h)
            assert J[i, :, j] == pytest.approx(d, abs=1e-7)


def test_the_block_correlates_within_a_group_and_skips_unmeasured_policies():
    m = analysis_script("policy_sensitivity")
    names = m.GROUPS["ferl_fixed skippers"]
    results = {n: {"samples": 10, "episodes": 3, "frobenius2_mean": 4.0 + i,
                   "spectral_mean": 2.0 + i, "spectral_p95": 3.0 + i}
               for i, n in enumerate(names)}
    falls = {n: {"blocks": [{"episodes": 100, "falls": 10 * i}]} for i, n in enumerate(names)}
    text = m.table(results, falls)
    assert "ferl_fixed skippers: Spearman's ρ between the mean spectral norm and the falls " \
           "+1.00 over 4 policies (exact permutation p = 0.08" in text
    del falls[names[0]]  # falls not measured: not in the row or the correlation
    text = m.table(results, falls)
    assert names[0] not in text and "over 3 policies" in text
    assert "runners" not in text  # a group with nothing measured has no rows
