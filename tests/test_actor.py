"""One actor: the policy file's network, a training worker's copy and the exported program
compute the same action from the same weights and statistics."""

import dataclasses

import numpy as np
import pytest
import torch
from conftest import random_policy

from ferl_drake.control.actor import ActorSpec, actor_state, build_mlp, normalize


def test_every_copy_of_the_actor_acts_alike():
    from ferl_drake.control.policy import NeuralPolicy
    from ferl_drake.training.export import _Deployed
    from ferl_drake.training.vec_env import ChunkRunner

    pf = dataclasses.replace(random_policy(act_dim=9, hidden=(16, 16)), activation="silu",
                             clip_obs=1.5)
    obs = np.random.default_rng(3).normal(0, 2, (5, 28))
    want = np.stack([NeuralPolicy(pf).act(o) for o in obs])
    spec = ActorSpec(state=pf.state_dict, hidden=list(pf.hidden), activation=pf.activation,
                     obs_dim=28, act_dim=9, log_std=np.zeros(9), norm_obs=True,
                     clip_obs=pf.clip_obs, epsilon=pf.epsilon)

    class _Venv:  # ChunkRunner reads only the action bounds here
        action_space = type("B", (), {"low": -np.ones(9), "high": np.ones(9)})

    runner = ChunkRunner(_Venv())
    runner.load(spec)
    x = torch.from_numpy(runner.normalize(obs, pf.obs_mean, pf.obs_var))
    with torch.no_grad():
        worker = np.clip(runner.head(runner.hidden(x)).numpy(), -1, 1)
        program = _Deployed(pf)(torch.from_numpy(obs).float()).numpy()
    assert np.allclose(worker, want, atol=1e-5) and np.allclose(program, want, atol=1e-5)
    assert np.abs(want).max() > 0.05  # the comparison is not between zeros


def test_normalization_clips_and_agrees_between_numpy_and_torch():
    obs, mean, var = np.array([10.0, -10.0, 0.5]), np.zeros(3), np.ones(3)
    n = normalize(obs, mean, var, 1e-8, 5.0)
    assert n.tolist() == pytest.approx([5.0, -5.0, 0.5], abs=1e-7)
    t = normalize(torch.from_numpy(obs), torch.from_numpy(mean), torch.from_numpy(var), 1e-8,
                  5.0)
    assert np.allclose(t.numpy(), n)


def test_sb3_names_map_onto_the_actor():
    net = build_mlp(4, (8, 8), 2, "tanh")
    sb3 = {f"mlp_extractor.policy_net.{k}": v for k, v in net.state_dict().items()
           if not k.startswith("4.")}
    sb3.update({"action_net.weight": net[4].weight, "action_net.bias": net[4].bias,
                "mlp_extractor.value_net.0.weight": torch.zeros(8, 4)})
    state = actor_state(sb3, num_layers=2)
    assert set(state) == set(net.state_dict())
    for k, v in net.state_dict().items():
        assert np.array_equal(state[k], v.numpy())
    with pytest.raises(ValueError, match="unknown activation 'gelu'"):
        build_mlp(4, (8,), 2, "gelu")


def test_a_worker_names_a_message_it_does_not_take():
    from ferl_drake.training.vec_env import _Group

    group = _Group.__new__(_Group)
    group.venv, group.runner, group.busy = None, None, 0.0
    with pytest.raises(TypeError, match="a worker takes the messages"):
        group.handle(("step", np.zeros(8)))


def test_the_config_accepts_exactly_the_activations_the_actor_builds():
    """One list of names: the config (torch-free) and the actor agree on every one."""
    from ferl_drake.control.actor import activation_name
    from ferl_drake.training.config import ConfigError, TrainConfig

    for name in ("silu", "tanh", "relu"):
        cfg = TrainConfig().replace(**{"network_settings.activation": name})
        net = build_mlp(3, (4,), 1, cfg.network_settings.activation)
        assert activation_name(net[1]) == name
        assert isinstance(net[1], torch.nn.Module) and net[1](torch.zeros(1)).shape == (1,)
    with pytest.raises(ConfigError, match="activation must be silu/tanh/relu, got 'gelu'"):
        TrainConfig().replace(**{"network_settings.activation": "gelu"})
