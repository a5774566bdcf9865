"""Training checkpoint (policy state + normalization) → the policy file the Drake system loads."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ferl_drake.control.observation import OBS_DIM
from ferl_drake.control.policy import PolicyFile, PolicyFileError
from ferl_drake.diagram import ActionScale
from ferl_drake.training.checkpoint import CheckpointError, read_checkpoint
from ferl_drake.training.config import ConfigError, from_dict, load_config

VEC_NORMALIZE_EPSILON = 1e-8  # SB3's VecNormalize default, which build_venv keeps


def actor_state(policy_state: dict, num_layers: int) -> dict:
    """SB3's actor (mlp_extractor.policy_net, action_net) as one Sequential's state dict."""
    out = {}
    for key, value in policy_state.items():
        if key.startswith("mlp_extractor.policy_net."):
            out[key[len("mlp_extractor.policy_net."):]] = value
        elif key.startswith("action_net."):
            out[f"{2 * num_layers}.{key[len('action_net.'):]}"] = value
    return {k: np.asarray(v.detach().cpu().numpy() if hasattr(v, "detach") else v,
                          dtype=np.float32) for k, v in out.items()}


def export_checkpoint(checkpoint: str | Path, out: str | Path) -> PolicyFile:
    """`checkpoint`: a checkpoint folder (checkpoints/step_N). Writes `out`, validated first."""
    ckpt = Path(checkpoint)
    if not ckpt.is_dir():
        raise PolicyFileError(f"checkpoint not found: {ckpt} (give a checkpoints/step_N folder)")
    try:
        state, payload, norm = read_checkpoint(ckpt)
    except CheckpointError as e:
        raise PolicyFileError(f"checkpoint {ckpt} is not usable: {e}") from None
    run = ckpt.parent.parent
    try:
        if state.get("config"):
            config = from_dict(state["config"])
        elif (run / "config.yaml").is_file():
            config = load_config(run / "config.yaml")
        else:
            raise PolicyFileError(f"checkpoint {ckpt} names no config and has no run folder")
    except ConfigError as e:
        raise PolicyFileError(f"checkpoint {ckpt}: its config is not valid: {e}") from None
    n = config.network_settings
    weights = actor_state(payload["policy"], n.num_layers)
    last = weights.get(f"{2 * n.num_layers}.weight")
    if last is None:
        raise PolicyFileError(f"checkpoint {ckpt}: no actor weights in model.pt")
    meta = {"timesteps": int(state["timesteps"]), "source": str(ckpt),
            "obs_rms_count": float(norm["count"])}
    if (run / "run.json").is_file():
        meta["run"] = json.loads((run / "run.json").read_text())
    mean, var, clip = norm["mean"], norm["var"], n.clip_obs
    if not n.normalize:  # normalization off: identity, no clipping
        mean, var, clip = np.zeros(OBS_DIM), np.full(OBS_DIM, 1.0 - VEC_NORMALIZE_EPSILON), \
            float("inf")
    pf = PolicyFile(
        state_dict=weights, hidden=(n.hidden_units,) * n.num_layers, obs_dim=OBS_DIM,
        act_dim=int(last.shape[0]), obs_mean=np.asarray(mean, float),
        obs_var=np.asarray(var, float), clip_obs=float(clip), epsilon=VEC_NORMALIZE_EPSILON,
        activation=n.activation, case=config.case,
        action_scale=ActionScale(joint=config.joint_scale).to_dict(), meta=meta)
    pf.save(out)  # validates before writing
    return pf
