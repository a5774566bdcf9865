"""SB3 checkpoint (PPO zip + VecNormalize statistics) → the policy file the Drake system loads."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import torch

from ferl_drake.control.observation import OBS_DIM
from ferl_drake.control.policy import PolicyFile, PolicyFileError
from ferl_drake.diagram import ActionScale
from ferl_drake.training.config import load_config


def policy_file_from_sb3(model, obs_rms, clip_obs: float, epsilon: float, meta=None):
    """The deterministic actor: mlp_extractor.policy_net followed by action_net."""
    policy = model.policy
    layers = list(policy.mlp_extractor.policy_net) + [policy.action_net]
    net = torch.nn.Sequential(*layers)
    linear = [m for m in layers if isinstance(m, torch.nn.Linear)]
    acts = {type(m).__name__ for m in layers if not isinstance(m, torch.nn.Linear)}
    activation = {"SiLU": "silu", "Tanh": "tanh", "ReLU": "relu"}[acts.pop()]
    obs_dim = linear[0].in_features
    if obs_dim != OBS_DIM:
        raise PolicyFileError(f"checkpoint observation size {obs_dim} does not match {OBS_DIM}")
    if obs_rms is None:
        raise PolicyFileError("checkpoint has no observation normalization statistics")
    return PolicyFile(
        state_dict={k: v.detach().cpu().numpy().copy() for k, v in net.state_dict().items()},
        hidden=tuple(m.out_features for m in linear[:-1]), obs_dim=obs_dim,
        act_dim=linear[-1].out_features, obs_mean=np.asarray(obs_rms.mean, dtype=float),
        obs_var=np.asarray(obs_rms.var, dtype=float), clip_obs=float(clip_obs),
        epsilon=float(epsilon), activation=activation, meta=meta or {})


def export_checkpoint(checkpoint: str | Path, out: str | Path) -> PolicyFile:
    """`checkpoint` is a checkpoint folder (model.zip + vecnormalize.pkl) or a model.zip."""
    from stable_baselines3 import PPO

    ckpt = Path(checkpoint)
    zip_path = ckpt / "model.zip" if ckpt.is_dir() else ckpt
    norm_path = zip_path.with_name("vecnormalize.pkl")
    if not zip_path.is_file():
        raise PolicyFileError(f"checkpoint not found: {zip_path}")
    if not norm_path.is_file():
        raise PolicyFileError(f"checkpoint {zip_path.parent} has no normalization statistics "
                              f"({norm_path.name} is missing)")
    try:
        model = PPO.load(zip_path, device="cpu")
    except Exception as e:
        raise PolicyFileError(f"checkpoint {zip_path} is not a readable PPO model: {e}") from None
    try:
        with open(norm_path, "rb") as f:
            norm = pickle.load(f)
    except Exception as e:
        raise PolicyFileError(f"normalization statistics {norm_path} are not readable: {e}") \
            from None
    meta = {"timesteps": int(model.num_timesteps), "source": str(zip_path)}
    state = zip_path.with_name("state.json")
    if state.is_file():
        meta |= json.loads(state.read_text())
    run = zip_path.parent.parent.parent
    if (run / "run.json").is_file():
        meta["run"] = json.loads((run / "run.json").read_text())
    obs_rms, clip_obs = getattr(norm, "obs_rms", None), norm.clip_obs
    if not getattr(norm, "norm_obs", True):  # normalization off: identity, no clipping
        from stable_baselines3.common.running_mean_std import RunningMeanStd

        obs_rms = RunningMeanStd(shape=(OBS_DIM,))
        obs_rms.mean[:], obs_rms.var[:] = 0.0, 1.0 - norm.epsilon
        clip_obs = float("inf")
    pf = policy_file_from_sb3(model, obs_rms, clip_obs, norm.epsilon, meta)
    pf.case = (meta.get("run") or {}).get("case", "")
    if (run / "config.yaml").is_file():  # the scale its actions were trained with
        joint = load_config(run / "config.yaml").joint_scale
        pf.action_scale = ActionScale(joint=joint).to_dict()
    pf.save(out)
    return pf
