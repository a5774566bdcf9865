import os

# One thread per test process: the suite runs on 2 cores and the models are tiny.
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import pytest

from ferl_drake.control.feedforward import FeedforwardParams, feedforward_angles
from ferl_drake.diagram import ActionScale


@pytest.fixture
def standing_action_rl():
    """The rl-case action whose joint targets are the feedforward's foot-down posture θ1."""
    theta1 = feedforward_angles(1, 0.0, 0.4, FeedforwardParams())
    return theta1 / np.tile(ActionScale().joint, 2)


def random_policy(act_dim=9, hidden=(32, 32), seed=0, case="ferl_varied"):
    """An untrained MLP in the policy-file format (weights from torch's default init)."""
    import torch

    from ferl_drake.control.actor import build_mlp
    from ferl_drake.control.policy import PolicyFile

    torch.manual_seed(seed)
    net = build_mlp(28, hidden, act_dim, "tanh")
    rng = np.random.default_rng(seed)
    return PolicyFile(
        state_dict={k: v.detach().numpy().copy() for k, v in net.state_dict().items()},
        hidden=tuple(hidden), obs_dim=28, act_dim=act_dim,
        obs_mean=rng.normal(0, 0.1, 28), obs_var=rng.uniform(0.5, 2.0, 28), case=case)
