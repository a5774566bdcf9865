"""The actor, written once: its network, its observation normalization, and SB3's names for it.

Every place that runs a trained actor uses these: the policy file and its Drake system
(control/policy.py), the training workers' copy (training/vec_env.py's ChunkRunner, sent as an
``ActorSpec`` by training/fast.py), and the exported programs (training/export.py).

- ``build_mlp``: Linear → activation per hidden layer, then a linear head (SB3's
  ``mlp_extractor.policy_net`` followed by ``action_net``, as one Sequential);
- ``normalize``: VecNormalize's clip((obs − mean) / sqrt(var + eps), −clip, clip);
- ``actor_state``: an SB3 policy's state dict → that Sequential's.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from ferl_drake.control.activations import TORCH_CLASSES

ACTIVATIONS = {name: getattr(torch.nn, cls) for name, cls in TORCH_CLASSES.items()}


def build_mlp(obs_dim: int, hidden, act_dim: int, activation: str) -> torch.nn.Sequential:
    """The actor network (float32, untrained); ValueError for an unknown activation."""
    if activation not in ACTIVATIONS:
        raise ValueError(f"unknown activation {activation!r}; known: {sorted(ACTIVATIONS)}")
    layers, width = [], obs_dim
    for h in hidden:
        layers += [torch.nn.Linear(width, h), ACTIVATIONS[activation]()]
        width = h
    layers.append(torch.nn.Linear(width, act_dim))
    return torch.nn.Sequential(*layers)


def activation_name(module: torch.nn.Module) -> str:
    """The ACTIVATIONS key of an activation module."""
    return {cls: name for name, cls in ACTIVATIONS.items()}[type(module)]


def normalize(obs, mean, var, epsilon: float, clip: float):
    """VecNormalize's observation normalization (numpy arrays, or torch tensors)."""
    if isinstance(obs, torch.Tensor):
        return torch.clamp((obs - mean) / torch.sqrt(var + epsilon), -clip, clip)
    return np.clip((obs - mean) / np.sqrt(var + epsilon), -clip, clip)


def actor_state(policy_state: dict, num_layers: int) -> dict:
    """SB3's actor (mlp_extractor.policy_net, action_net) as one Sequential's state dict of
    float32 arrays."""
    out = {}
    for key, value in policy_state.items():
        if key.startswith("mlp_extractor.policy_net."):
            out[key[len("mlp_extractor.policy_net."):]] = value
        elif key.startswith("action_net."):
            out[f"{2 * num_layers}.{key[len('action_net.'):]}"] = value
    return {k: np.asarray(v.detach().cpu().numpy() if hasattr(v, "detach") else v,
                          dtype=np.float32) for k, v in out.items()}


@dataclasses.dataclass
class ActorSpec:
    """What a training worker needs to act as the trainer's policy does (the fast path)."""

    state: dict  # build_mlp's state dict, numpy arrays
    hidden: list[int]
    activation: str
    obs_dim: int
    act_dim: int
    log_std: np.ndarray  # the Gaussian's log standard deviations
    norm_obs: bool  # VecNormalize's settings
    clip_obs: float
    epsilon: float
    bf16: bool = False  # the hidden layers in bf16, as the trainer's autocast computes them

    def build(self) -> torch.nn.Sequential:
        net = build_mlp(self.obs_dim, self.hidden, self.act_dim, self.activation)
        net.load_state_dict({k: torch.from_numpy(np.asarray(v)) for k, v in self.state.items()})
        return net
