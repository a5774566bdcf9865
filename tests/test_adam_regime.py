"""analysis/adam_regime.py: where Adam's ε takes over its step, from a checkpoint's state."""

import pytest
import torch
from conftest import analysis_script


class Policy(torch.nn.Module):
    """SB3's ActorCriticPolicy's parameter names, tiny."""

    def __init__(self):
        super().__init__()
        self.log_std = torch.nn.Parameter(torch.zeros(2))
        self.mlp_extractor = torch.nn.Module()
        self.mlp_extractor.policy_net = torch.nn.Linear(3, 4)
        self.mlp_extractor.value_net = torch.nn.Linear(3, 4)
        self.action_net = torch.nn.Linear(4, 2)
        self.value_net = torch.nn.Linear(4, 1)


GRADIENTS = {"log_std": 3e-4, "mlp_extractor.policy_net": 1e-6, "action_net": 1e-5,
             "mlp_extractor.value_net": 2e-3, "value_net": 2e-3}


def payload(steps=7, eps=1e-5):
    """A policy and its Adam after `steps` updates of constant gradients, one size a group."""
    p = Policy()
    opt = torch.optim.Adam(p.parameters(), lr=1e-4, eps=eps)
    for _ in range(steps):
        for name, q in p.named_parameters():
            q.grad = torch.full_like(q, next(g for k, g in GRADIENTS.items()
                                             if name.startswith(k)))
        opt.step()
    return {"policy": p.state_dict(), "optimizer": opt.state_dict()}


def test_constant_gradients_give_their_size_and_adams_factor():
    """With a constant gradient g the bias-corrected √v̂ is |g| after any number of steps, and
    the factor g / (g + ε): SGD-like for the hidden layers' 1e-6, about half for 1e-5."""
    ar = analysis_script("adam_regime")
    for steps in (1, 7):
        r = ar.regime(payload(steps))
        assert r["eps"] == 1e-5 and r["updates"] == steps
        g = r["groups"]
        for group, size in (("actor hidden", 1e-6), ("action head", 1e-5), ("log-std", 3e-4),
                            ("critic", 2e-3)):
            assert g[group]["median_rms"] == pytest.approx(size, rel=1e-4)
            assert g[group]["factor"] == pytest.approx(size / (size + 1e-5), rel=1e-4)
        assert g["actor hidden"]["below_eps"] == 1.0 and g["critic"]["below_eps"] == 0.0
    # with ML-Agents' ε the same gradients are far above it: Adam ignores their scale
    assert ar.regime(payload(eps=1e-8))["groups"]["actor hidden"]["factor"] > 0.99


def test_a_state_that_does_not_match_the_policy_is_refused():
    ar = analysis_script("adam_regime")
    fresh = Policy()
    no_update = {"policy": fresh.state_dict(),
                 "optimizer": torch.optim.Adam(fresh.parameters()).state_dict()}
    with pytest.raises(ValueError, match="no Adam state"):
        ar.regime(no_update)
    other = payload()
    other["policy"] = {**other["policy"], "extra": torch.zeros(3)}
    with pytest.raises(ValueError, match="holds 9 parameters, the policy 10"):
        ar.regime(other)
    with pytest.raises(ValueError, match="single-group optimizer"):
        ar.regime({"policy": other["policy"]})
