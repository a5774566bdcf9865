"""Training checkpoint (policy state + normalization) → the policy file the Drake system loads."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import torch

from ferl_drake.control.actor import actor_state, normalize
from ferl_drake.control.observation import OBS_DIM
from ferl_drake.control.policy import PolicyFile, PolicyFileError
from ferl_drake.training.checkpoint import CheckpointError, read_checkpoint
from ferl_drake.training.config import ConfigError, from_dict, load_config

VEC_NORMALIZE_EPSILON = 1e-8  # SB3's VecNormalize default, which build_venv keeps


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
    if "log_std" in payload["policy"]:  # the Gaussian's std there: the noise training acted
        # with (the policy runs its mean; analysis/action_noise.py adds this noise back)
        meta["action_std"] = [float(x) for x in payload["policy"]["log_std"].exp()]
    if (run / "run.json").is_file():
        meta["run"] = json.loads((run / "run.json").read_text())
    spec = config.robot_spec() if config.env.robot else None
    n_obs = OBS_DIM if spec is None else spec.observation_size
    mean, var, clip = norm["mean"], norm["var"], n.clip_obs
    if not n.normalize:  # normalization off: identity, no clipping
        mean, var, clip = np.zeros(n_obs), np.full(n_obs, 1.0 - VEC_NORMALIZE_EPSILON), \
            float("inf")
    if spec is not None:  # another robot: its spec is its setting
        from ferl_drake.robot import spec_to_dict

        pf = PolicyFile(
            state_dict=weights, hidden=(n.hidden_units,) * n.num_layers, obs_dim=n_obs,
            act_dim=int(last.shape[0]), obs_mean=np.asarray(mean, float),
            obs_var=np.asarray(var, float), clip_obs=float(clip),
            epsilon=VEC_NORMALIZE_EPSILON, activation=n.activation, case=config.case,
            model=spec.model, meta=meta, plant=dataclasses.asdict(config.plant_options()),
            robot=spec_to_dict(spec))
        pf.save(out)
        return pf
    pf = PolicyFile(
        state_dict=weights, hidden=(n.hidden_units,) * n.num_layers, obs_dim=OBS_DIM,
        act_dim=int(last.shape[0]), obs_mean=np.asarray(mean, float),
        obs_var=np.asarray(var, float), clip_obs=float(clip), epsilon=VEC_NORMALIZE_EPSILON,
        activation=n.activation, case=config.case, model=config.env.model,
        feedforward=dataclasses.asdict(config.feedforward.params()),
        action_scale=config.action_scale().to_dict(), meta=meta,
        plant=dataclasses.asdict(config.plant_options()), setting=config.setting().to_dict())
    pf.save(out)  # validates before writing
    return pf


class _Deployed(torch.nn.Module):
    """What a policy file computes, as one module: normalize, clip, MLP, clip to [−1, 1]."""

    def __init__(self, pf: PolicyFile):
        super().__init__()
        self.net = pf.build_mlp().float()
        self.register_buffer("mean", torch.as_tensor(pf.obs_mean, dtype=torch.float32))
        self.register_buffer("var", torch.as_tensor(pf.obs_var, dtype=torch.float32))
        self.epsilon = float(pf.epsilon)
        self.clip_obs = float(min(pf.clip_obs, 3.0e38))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = normalize(obs, self.mean, self.var, self.epsilon, self.clip_obs)
        return torch.clamp(self.net(x), -1.0, 1.0)


def export_program(policy: str | Path | PolicyFile, out: str | Path) -> Path:
    """The deterministic policy as a ``torch.export`` program (.pt2: a graph and its weights,
    for AOTInductor/C++ and other runtimes; TorchScript is deprecated in torch 2.13): input
    observations (N, 28) float32, output actions (N, 8 or 9) in [−1, 1], before the action
    scale — its case and scale are in the file's extra ``ferl_drake.json``."""
    pf = policy if isinstance(policy, PolicyFile) else PolicyFile.load(policy)
    batch = torch.export.Dim("batch", min=1, max=65536)
    program = torch.export.export(_Deployed(pf).eval(), (torch.zeros(2, pf.obs_dim),),
                                  dynamic_shapes={"obs": {0: batch}})
    # The setting travels with the program: a runtime needs the model, feedforward, action
    # scale and plant the policy was trained with, not only its case.
    extra = {"ferl_drake.json": json.dumps({"case": pf.default_case,
                                            "action_scale": pf.action_scale,
                                            "setting": {} if pf.robot else
                                            pf.trained_setting.to_dict(),
                                            "robot": pf.robot,
                                            "obs_dim": pf.obs_dim, "act_dim": pf.act_dim,
                                            "meta": pf.meta})}
    out = Path(out)
    need = 4 * sum(np.asarray(v).size for v in pf.state_dict.values()) + (1 << 20)
    free = shutil.disk_usage(out.parent if out.parent.exists() else Path.cwd()).free
    if free < 2 * need:
        raise OSError(f"{out.parent}: {free:,} bytes free, the program needs ~{need:,}")
    # Written under its own name in a private folder beside the target, then renamed: the
    # archive's inner folder takes the file's name, so a temporary name would end up inside.
    from ferl_drake import atomic

    out.parent.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        tmp = folder / (out.name if out.suffix == ".pt2" else out.name + ".pt2")
        try:
            torch.export.save(program, str(tmp), extra_files=extra)
        except RuntimeError as e:  # torch reports a failed write (disk full) as RuntimeError
            raise OSError(f"{out}: writing the program failed: {str(e).splitlines()[0]}") \
                from None
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, out)
        atomic.fsync_dir(out.parent)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return out
