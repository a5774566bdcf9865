"""analysis/policy_sensitivity.py: the Jacobian it measures and the block's rank correlations."""

import math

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
    n = len(names)  # a perfect rank order: only it and its reverse are as extreme
    assert "ferl_fixed skippers: Spearman's ρ between the mean spectral norm and the falls " \
           f"+1.00 over {n} policies (exact permutation p = {2 / math.factorial(n):.2f}" in text
    del falls[names[0]]  # falls not measured: not in the row or the correlation
    text = m.table(results, falls)
    assert names[0] not in text and f"over {n - 1} policies" in text
    assert "runners" not in text  # a group with nothing measured has no rows


def test_the_cache_loop_measures_what_it_lacks_and_saves_each_at_once(tmp_path):
    """ferl_drake.figures.measure_into_cache, the scripts' loop: a cached result it accepts is
    kept, the rest measured in order, and the file holds each as soon as it is measured."""
    import json

    from ferl_drake.figures import measure_into_cache

    cache = tmp_path / "c.json"
    cache.write_text(json.dumps({"a": {"episodes": 3}, "b": {"episodes": 1}}))
    seen = []

    def measure(name):
        seen.append((name, json.loads(cache.read_text())["b"]))
        return {"episodes": 3}

    out = measure_into_cache(cache, ["a", "b", "c"], measure,
                             cached=lambda r: r["episodes"] == 3)
    assert [n for n, _ in seen] == ["b", "c"]
    assert seen[0][1] == {"episodes": 1} and seen[1][1] == {"episodes": 3}  # b saved first
    assert json.loads(cache.read_text()) == out == {n: {"episodes": 3} for n in "abc"}
    measure_into_cache(cache, ["a"], measure)  # no `cached`: measured again
    assert [n for n, _ in seen] == ["b", "c", "a"]
