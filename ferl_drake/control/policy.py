"""The neural feedback: a torch MLP with observation normalization, as a Drake LeafSystem."""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path

import numpy as np
import torch
from pydrake.systems.framework import LeafSystem

from ferl_drake.control.observation import OBS_DIM

POLICY_FORMAT = "ferl_drake.policy.v1"


class PolicyFileError(ValueError):
    """A policy file is missing, corrupt, or does not fit this robot/case."""


@dataclasses.dataclass
class PolicyFile:
    """Everything the diagram needs to run a trained policy; see docs/api.md#policy-files.

    Normalization follows stable-baselines3's VecNormalize:
    obs_n = clip((obs − mean) / sqrt(var + eps), −clip_obs, clip_obs).
    """

    state_dict: dict
    hidden: tuple[int, ...]
    obs_dim: int
    act_dim: int
    obs_mean: np.ndarray
    obs_var: np.ndarray
    clip_obs: float = 10.0
    epsilon: float = 1e-8
    activation: str = "tanh"
    case: str = ""
    action_scale: dict = dataclasses.field(default_factory=dict)  # ActionScale; {}: default
    meta: dict = dataclasses.field(default_factory=dict)

    def build_mlp(self) -> torch.nn.Sequential:
        act = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "silu": torch.nn.SiLU}[
            self.activation]
        layers, width = [], self.obs_dim
        for h in self.hidden:
            layers += [torch.nn.Linear(width, h), act()]
            width = h
        layers.append(torch.nn.Linear(width, self.act_dim))
        net = torch.nn.Sequential(*layers).double()
        net.load_state_dict({k: torch.as_tensor(v, dtype=torch.float64)
                             for k, v in self.state_dict.items()})
        return net.eval()

    @property
    def default_case(self) -> str:
        """The case it was trained for, else the one its action size implies."""
        return self.case or {8: "ferl_fixed", 9: "ferl_varied"}[self.act_dim]

    def save(self, path: str | Path) -> None:
        """Atomic write (temp file + rename): a crash never leaves a half-written policy."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = dataclasses.asdict(self) | {"format": POLICY_FORMAT}
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        os.close(fd)
        try:
            torch.save(payload, tmp)
            os.chmod(tmp, 0o644)  # mkstemp makes it private; a policy file is for sharing
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    @classmethod
    def load(cls, path: str | Path) -> "PolicyFile":
        path = Path(path)
        if not path.is_file():
            raise PolicyFileError(f"policy file not found: {path}")
        try:
            payload = torch.load(path, map_location="cpu", weights_only=False)
        except Exception as e:  # torch raises many types for corrupt archives
            raise PolicyFileError(f"policy file {path} is not readable: {e}") from None
        if not isinstance(payload, dict) or payload.pop("format", None) != POLICY_FORMAT:
            raise PolicyFileError(f"policy file {path} is not a {POLICY_FORMAT} file")
        try:
            pf = cls(**payload)
        except TypeError as e:
            raise PolicyFileError(f"policy file {path} has wrong fields: {e}") from None
        pf.obs_mean = np.asarray(pf.obs_mean, dtype=float)
        pf.obs_var = np.asarray(pf.obs_var, dtype=float)
        pf.validate(str(path))
        return pf

    def validate(self, where: str = "policy") -> None:
        if self.obs_dim != OBS_DIM:
            raise PolicyFileError(
                f"{where}: observation size {self.obs_dim} does not match the env's {OBS_DIM}")
        if self.obs_mean.shape != (OBS_DIM,) or self.obs_var.shape != (OBS_DIM,):
            raise PolicyFileError(
                f"{where}: normalization statistics must have shape ({OBS_DIM},), got "
                f"{self.obs_mean.shape} and {self.obs_var.shape}")
        try:
            self.build_mlp()
        except (RuntimeError, KeyError) as e:
            raise PolicyFileError(f"{where}: weights do not fit the network: {e}") from None

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon),
                       -self.clip_obs, self.clip_obs)


class NeuralPolicy(LeafSystem):
    """Deterministic MLP feedback a = clip(MLP(normalize(obs)), −1, 1).

    Input ``observation`` (the paper's 28); output ``action`` (8 or 9). The output is direct
    feedthrough: the diagram evaluates it once per plant step from the state at the start of
    the step, exactly as the Gymnasium env applies an action.
    """

    def __init__(self, policy: PolicyFile):
        super().__init__()
        policy.validate()
        self.policy = policy
        self._net = policy.build_mlp()
        self._obs = self.DeclareVectorInputPort("observation", OBS_DIM)
        self.DeclareVectorOutputPort("action", policy.act_dim, self._calc_action)

    def observation(self, context) -> np.ndarray:
        return self._obs.Eval(context)

    def act(self, obs: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            a = self._net(torch.from_numpy(self.policy.normalize(obs))).numpy()
        return np.clip(a, -1.0, 1.0)

    def _calc_action(self, context, output):
        output.SetFromVector(self.act(self.observation(context)))
