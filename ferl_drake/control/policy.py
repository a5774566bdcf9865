"""The neural feedback: a torch MLP with observation normalization, as a Drake LeafSystem."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import torch
from pydrake.systems.framework import LeafSystem

from ferl_drake import atomic
from ferl_drake.control.actor import ACTIVATIONS, build_mlp, normalize
from ferl_drake.control.feedforward import FeedforwardParams
from ferl_drake.control.observation import OBS_DIM
from ferl_drake.resources import CURRENT_MODEL, model_file, resolve_model

# v2: tensors and plain values only, read with torch.load(weights_only=True): loading a policy
# file runs no code. v1 (numpy arrays inside) is still read, through an allowlist of numpy's
# array constructors only; `ferl migrate` rewrites a v1 file as v2.
POLICY_FORMAT = "ferl_drake.policy.v2"
POLICY_FORMAT_V1 = "ferl_drake.policy.v1"
# What an empty action_scale meant in v1 files (ActionScale() then); in v2, empty means the
# case's own default (ActionScale.for_case).
V1_DEFAULT_ACTION_SCALE = {"joint": [0.3, 1.0, 1.0, 0.6], "fixed_t_step": 0.4,
                           "t_step_range": [0.2, 0.6]}
# What a file's `model` named before the models were versioned (2026-12-16): a fixed
# record, not the moving alias resources.MODEL_ALIASES.
LEGACY_MODEL_NAMES = {"ranger_max": "ranger_max_v2"}
# Bounds checked before anything is allocated (docs/reliability.md#memory): a policy file's
# archive may hold at most MAX_FILE_BYTES once uncompressed, its network MAX_LAYERS hidden layers
# of at most MAX_WIDTH units.
MAX_FILE_BYTES = 64 << 20
MAX_LAYERS, MAX_WIDTH = 16, 4096


def _numpy_globals() -> list:
    """What a v1 file's numpy arrays need from the unpickler: array and dtype constructors."""
    from numpy._core.multiarray import _reconstruct

    dtypes = [type(np.dtype(t)) for t in ("float64", "float32", "int64", "int32", "bool")]
    return [_reconstruct, np.ndarray, np.dtype, *dtypes]


def safe_torch_load(path: str | Path, allow_numpy: bool = False):
    """torch.load that cannot run code from the file (weights_only); ``allow_numpy`` adds
    numpy's array constructors to the allowlist (for v1 policy files)."""
    if allow_numpy:
        with torch.serialization.safe_globals(_numpy_globals()):
            return torch.load(path, map_location="cpu", weights_only=True)
    return torch.load(path, map_location="cpu", weights_only=True)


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
    # ActionScale.to_dict() it was trained with; {}: the case's default (ActionScale.for_case)
    action_scale: dict = dataclasses.field(default_factory=dict)
    meta: dict = dataclasses.field(default_factory=dict)
    # The versioned robot model it was trained on (resources.model_file). Files from before
    # the field load as ranger_max_v1 (all trained on its stiff soles); files from before the
    # versioned names say "ranger_max", which then meant ranger_max_v2 (LEGACY_MODEL_NAMES).
    model: str = CURRENT_MODEL
    # FeedforwardParams fields it was trained with; {}: the defaults (every file before it).
    feedforward: dict = dataclasses.field(default_factory=dict)
    # PlantOptions fields it was trained with; {}: the defaults (every file before the field:
    # their drifting quaternion is PlantOptions(unit_quaternion=False), asked for explicitly).
    plant: dict = dataclasses.field(default_factory=dict)
    # The whole Setting it was trained in (ferl_drake.setting, Setting.to_dict); {}: files from
    # before it, whose setting is assembled from the fields above. When present it must agree
    # with them (validate checks), and it is what `setting` returns.
    setting: dict = dataclasses.field(default_factory=dict)
    # Another robot's spec (ferl_drake.robot.spec_to_dict) for a policy trained on it
    # (ferl_drake/Robot-v0); {}: Ranger Max. With it, the Ranger Max fields above (model,
    # feedforward, action_scale, setting) are unused and must be empty or default.
    robot: dict = dataclasses.field(default_factory=dict)

    @property
    def robot_spec(self):
        """The RobotSpec of a policy trained on another robot, else None."""
        if not self.robot:
            return None
        from ferl_drake.robot import SpecError, spec_from_dict

        try:
            return spec_from_dict(self.robot, "the policy's robot")
        except SpecError as e:
            raise PolicyFileError(str(e)) from None

    @property
    def trained_setting(self):
        """The Setting it was trained in: the stored one, else assembled from the fields."""
        if self.robot:
            raise PolicyFileError(f"this policy was trained on the robot "
                                  f"{self.robot.get('name')!r}, not Ranger Max: run it in "
                                  f"ferl_drake/Robot-v0 (RobotEnv(policy=...))")
        from ferl_drake.diagram import ActionScale
        from ferl_drake.setting import Setting, SettingError

        try:
            if self.setting:
                return Setting.from_dict(self.setting)
            scale = ActionScale.from_dict(self.action_scale) if self.action_scale else None
            return Setting(case=self.default_case, model=self.model,
                           feedforward=self.feedforward_params, action_scale=scale,
                           plant=self.plant_options)
        except (SettingError, ValueError) as e:
            raise PolicyFileError(f"the policy's setting: {e}") from None

    def build_mlp(self) -> torch.nn.Sequential:
        """The actor (control/actor.py) with the file's weights, in float64."""
        try:
            net = build_mlp(self.obs_dim, self.hidden, self.act_dim, self.activation).double()
        except ValueError as e:
            raise PolicyFileError(str(e)) from None
        net.load_state_dict({k: torch.as_tensor(v, dtype=torch.float64)
                             for k, v in self.state_dict.items()})
        return net.eval()

    @property
    def model_path(self) -> Path:
        """The SDF of the robot it was trained on (the env and diagrams use it by default)."""
        try:
            return model_file(self.model)
        except (ValueError, FileNotFoundError) as e:
            raise PolicyFileError(f"the policy's robot model: {e}") from None

    @property
    def feedforward_params(self) -> FeedforwardParams:
        """The stepping feedforward it was trained with (the env and diagrams use it)."""
        ff = {k: tuple(v) if isinstance(v, (list, tuple)) else v
              for k, v in dict(self.feedforward).items()}
        try:
            return FeedforwardParams(**ff)
        except (TypeError, ValueError) as e:
            raise PolicyFileError(f"the policy's feedforward: {e}") from None

    @property
    def trained_mended(self) -> bool:
        """Whether it was trained in the unit-quaternion physics: files exported since the
        mend record their plant; an empty record is a file from before it."""
        return self.plant.get("unit_quaternion") is True

    @property
    def plant_options(self):
        """The plant it was trained in (the env and diagrams use it unless given another)."""
        from ferl_drake.model import PlantOptions

        try:
            return PlantOptions(**dict(self.plant))
        except (TypeError, ValueError) as e:
            raise PolicyFileError(f"the policy's plant options: {e}") from None

    @property
    def default_case(self) -> str:
        """The case it was trained for, else the one its action size implies."""
        return self.case or {8: "ferl_fixed", 9: "ferl_varied"}[self.act_dim]

    def save(self, path: str | Path) -> None:
        """Atomic write (temp file + fsync + rename): a crash never leaves a half-written file.
        Format v2: tensors and plain values only."""
        self.validate(str(path))
        payload = {
            "format": POLICY_FORMAT,
            "state_dict": {k: torch.as_tensor(np.asarray(v)) for k, v in self.state_dict.items()},
            "hidden": [int(h) for h in self.hidden], "obs_dim": int(self.obs_dim),
            "act_dim": int(self.act_dim), "obs_mean": torch.as_tensor(self.obs_mean),
            "obs_var": torch.as_tensor(self.obs_var), "clip_obs": float(self.clip_obs),
            "epsilon": float(self.epsilon), "activation": str(self.activation),
            "case": str(self.case), "action_scale": _plain(self.action_scale),
            "meta": _plain(self.meta), "model": resolve_model(str(self.model)),
            "feedforward": _plain(self.feedforward), "plant": _plain(self.plant),
            "setting": _plain(self.setting), "robot": _plain(self.robot),
        }
        with atomic.atomic_path(path) as tmp:
            torch.save(payload, tmp)

    @classmethod
    def load(cls, path: str | Path) -> "PolicyFile":
        """A policy file by path, or by its name in the policy manifest (e.g.
        ``"ferl_varied_v2_ds0_s2_8M"``: fetched and hash-checked, ferl_drake.manifest)."""
        path = Path(path)
        if not path.is_file() and len(path.parts) == 1:  # a bare name: the manifest's
            from ferl_drake.manifest import ManifestError, fetch, load_manifest

            try:
                known = path.name.removesuffix(".pt") in load_manifest()
            except ManifestError:
                known = False
            if not known:
                raise PolicyFileError(f"policy file not found: {path} (nor a policy of that "
                                      f"name in the manifest)")
            try:
                path = fetch(path.name.removesuffix(".pt"))
            except ManifestError as e:
                raise PolicyFileError(f"policy {path.name!r}: {e}") from None
        if not path.is_file():
            raise PolicyFileError(f"policy file not found: {path}")
        _check_archive_size(path)
        try:
            payload = safe_torch_load(path)
        except Exception as e:  # torch raises many types for corrupt or unsafe archives
            first = str(e)
            try:  # a v1 file: numpy arrays, read through numpy's constructors only
                payload = safe_torch_load(path, allow_numpy=True)
            except Exception:
                raise PolicyFileError(
                    f"policy file {path} is not readable as a ferl_drake policy (it may be "
                    f"corrupt, or hold objects other than tensors and plain values, which are "
                    f"never loaded): {first.splitlines()[0][:300]}") from None
        if not isinstance(payload, dict) or payload.get("format") not in (POLICY_FORMAT,
                                                                          POLICY_FORMAT_V1):
            raise PolicyFileError(f"policy file {path} is not a {POLICY_FORMAT} file")
        payload = dict(payload)
        payload.setdefault("model", "ranger_max_v1")
        if isinstance(payload["model"], str):
            payload["model"] = LEGACY_MODEL_NAMES.get(payload["model"], payload["model"])
        if payload.pop("format") == POLICY_FORMAT_V1 and not payload.get("action_scale"):
            # v1 files without a scale were trained with the then default of every case
            payload["action_scale"] = dict(V1_DEFAULT_ACTION_SCALE)
        try:
            pf = cls(**payload)
        except TypeError as e:
            raise PolicyFileError(f"policy file {path} has wrong fields: {e}") from None
        try:
            pf.state_dict = {str(k): np.asarray(v, dtype=np.float32)
                             for k, v in dict(pf.state_dict).items()}
            pf.obs_mean = np.asarray(pf.obs_mean, dtype=float)
            pf.obs_var = np.asarray(pf.obs_var, dtype=float)
            pf.hidden = tuple(int(h) for h in pf.hidden)
        except (TypeError, ValueError) as e:
            raise PolicyFileError(f"policy file {path} has malformed fields: {e}") from None
        pf.validate(str(path))
        return pf

    def validate(self, where: str = "policy") -> None:
        """Everything the diagram relies on, checked before the file is used or written."""
        if not isinstance(self.obs_dim, int) or not isinstance(self.act_dim, int):
            raise PolicyFileError(f"{where}: obs_dim and act_dim must be integers")
        for name in ("clip_obs", "epsilon"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise PolicyFileError(f"{where}: {name} must be a number, got {value!r}")
        if not isinstance(self.activation, str) or self.activation not in ACTIVATIONS:
            raise PolicyFileError(f"{where}: unknown activation {self.activation!r}; known: "
                                  f"{sorted(ACTIVATIONS)}")
        if not isinstance(self.meta, dict):
            raise PolicyFileError(f"{where}: meta must be a mapping")
        try:
            from ferl_drake.diagram import ActionScale

            ActionScale.from_dict(self.action_scale or None)
        except (TypeError, ValueError) as e:
            raise PolicyFileError(f"{where}: action_scale: {e}") from None
        if not isinstance(self.robot, dict):
            raise PolicyFileError(f"{where}: robot must be a mapping (a robot spec)")
        spec = self.robot_spec
        n_obs = OBS_DIM if spec is None else spec.observation_size
        n_act = 8 if spec is None else len(spec.joints)
        if self.act_dim not in (n_act, n_act + 1):
            raise PolicyFileError(f"{where}: {self.act_dim} actions; its robot's policies have "
                                  f"{n_act} (rl, ferl_fixed) or {n_act + 1} (ferl_varied)")
        if self.obs_dim != n_obs:
            raise PolicyFileError(
                f"{where}: observation size {self.obs_dim} does not match the env's {n_obs}")
        std = self.meta.get("action_std")  # training's exploration noise, written at export
        if std is not None and not (
                isinstance(std, list) and len(std) == self.act_dim
                and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                        and math.isfinite(x) and x > 0 for x in std)):
            raise PolicyFileError(f"{where}: meta.action_std must be {self.act_dim} positive "
                                  f"finite numbers, got {std!r}"[:300])
        if self.obs_mean.shape != (n_obs,) or self.obs_var.shape != (n_obs,):
            raise PolicyFileError(
                f"{where}: normalization statistics must have shape ({n_obs},), got "
                f"{self.obs_mean.shape} and {self.obs_var.shape}")
        if not (np.all(np.isfinite(self.obs_mean)) and np.all(np.isfinite(self.obs_var))
                and np.all(self.obs_var >= 0)):
            raise PolicyFileError(f"{where}: normalization statistics must be finite, with "
                                  f"variances >= 0")
        if not (isinstance(self.hidden, (tuple, list)) and 1 <= len(self.hidden) <= MAX_LAYERS
                and all(isinstance(h, int) and 1 <= h <= MAX_WIDTH for h in self.hidden)):
            raise PolicyFileError(f"{where}: hidden must be 1..{MAX_LAYERS} layer widths in "
                                  f"1..{MAX_WIDTH}, got {self.hidden!r}"[:300])
        widths = [self.obs_dim, *self.hidden, self.act_dim]
        expected = {}
        for i, (a, b) in enumerate(zip(widths, widths[1:])):
            expected[f"{2 * i}.weight"], expected[f"{2 * i}.bias"] = (b, a), (b,)
        shapes = {k: tuple(np.shape(v)) for k, v in dict(self.state_dict).items()}
        if shapes != expected:
            raise PolicyFileError(f"{where}: the weights do not fit the network {widths}: "
                                  f"shapes {shapes}"[:400])
        if not (self.clip_obs > 0 and self.epsilon >= 0 and not math.isnan(self.clip_obs)):
            raise PolicyFileError(f"{where}: clip_obs must be > 0 and epsilon >= 0, got "
                                  f"{self.clip_obs} and {self.epsilon}")
        if spec is not None:
            if self.setting or self.feedforward or self.action_scale:
                raise PolicyFileError(f"{where}: a policy of robot {spec.name!r} has no Ranger "
                                      f"Max setting, feedforward or action_scale")
            if not self.case:
                raise PolicyFileError(f"{where}: a policy of robot {spec.name!r} names its case")
        else:
            _ = self.model_path  # a shipped robot model, else a PolicyFileError naming it
        if not isinstance(self.feedforward, dict):
            raise PolicyFileError(f"{where}: feedforward must be a mapping of "
                                  f"FeedforwardParams fields")
        _ = self.feedforward_params  # raises a PolicyFileError naming the problem
        if not isinstance(self.plant, dict):
            raise PolicyFileError(f"{where}: plant must be a mapping of PlantOptions fields")
        _ = self.plant_options
        if not isinstance(self.setting, dict):
            raise PolicyFileError(f"{where}: setting must be a mapping (Setting.to_dict)")
        s = self.trained_setting if spec is None else None
        if self.setting:
            from ferl_drake.diagram import ActionScale

            scale = ActionScale.from_dict(self.action_scale) if self.action_scale else \
                ActionScale.for_case(self.default_case)
            parts = {"case": s.case == self.default_case,
                     "model": s.model == resolve_model(self.model),
                     "feedforward": s.feedforward == self.feedforward_params,
                     "action_scale": s.action_scale == scale,
                     "plant": s.plant == self.plant_options}
            wrong = [k for k, ok in parts.items() if not ok]
            if wrong:
                raise PolicyFileError(f"{where}: its setting disagrees with its fields {wrong}")
        if self.case and self.case not in ("rl", "ferl_fixed", "ferl_varied"):
            raise PolicyFileError(f"{where}: unknown case {self.case!r}")
        if self.case and (self.act_dim == n_act + 1) != (self.case == "ferl_varied"):
            raise PolicyFileError(f"{where}: case {self.case!r} does not have {self.act_dim} "
                                  f"actions")
        try:
            net = self.build_mlp()
        except (RuntimeError, KeyError, TypeError, ValueError) as e:
            raise PolicyFileError(f"{where}: weights do not fit the network: {e}") from None
        if not all(torch.isfinite(p).all() for p in net.parameters()):
            raise PolicyFileError(f"{where}: the network's weights contain NaN or inf")

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return normalize(obs, self.obs_mean, self.obs_var, self.epsilon, self.clip_obs)


def _check_archive_size(path: Path) -> None:
    """A policy file is a zip archive (torch.save); its members' uncompressed sizes are read
    from the directory, before anything is inflated: over MAX_FILE_BYTES is refused."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            total = sum(i.file_size for i in z.infolist())
    except (zipfile.BadZipFile, OSError):
        return  # not an archive: torch.load names the problem
    if total > MAX_FILE_BYTES:
        raise PolicyFileError(f"policy file {path} holds {total:,} bytes uncompressed; a policy "
                              f"file may hold at most {MAX_FILE_BYTES:,}")


def _plain(value):
    """A JSON-able copy (what a v2 file may hold besides tensors); numpy scalars → floats."""
    return json.loads(json.dumps(value, default=lambda o: o.tolist() if hasattr(o, "tolist")
                                 else str(o)))


class NeuralPolicy(LeafSystem):
    """Deterministic MLP feedback a = clip(MLP(normalize(obs)), −1, 1).

    Input ``observation`` (the paper's 28); output ``action`` (8 or 9). The output is direct
    feedthrough: the diagram evaluates it from the state at the start of each plant step, as
    the Gymnasium env applies an action. With ``period`` (the control period, where the plant
    steps finer: a config's ``env.plant_step``) it acts at each control tick and holds that
    action until the next, as the env does; None: it acts at every plant step.
    """

    def __init__(self, policy: PolicyFile, period: float | None = None):
        super().__init__()
        policy.validate()
        if period is not None and not (math.isfinite(period) and period > 0):
            raise ValueError(f"period must be a positive number of seconds, got {period!r}")
        self.policy = policy
        self.period = period
        self._net = policy.build_mlp()
        self._obs = self.DeclareVectorInputPort("observation", policy.obs_dim)
        self._action = self.DeclareVectorOutputPort("action", policy.act_dim, self._calc_action)
        if period is not None:
            # Why an unrestricted update: it runs beside the plant's step at a tick, from the
            # same pre-step context, so the held action is the one the plant stepped with.
            self._held = self.DeclareDiscreteState(policy.act_dim)
            self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._hold)

    def observation(self, context) -> np.ndarray:
        return self._obs.Eval(context)

    def act(self, obs: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            a = self._net(torch.from_numpy(self.policy.normalize(obs))).numpy()
        return np.clip(a, -1.0, 1.0)

    def _on_tick(self, t: float) -> bool:
        k = t / self.period
        return abs(k - round(k)) < 1e-6

    def _hold(self, context, state):
        state.get_mutable_discrete_state(self._held).SetFromVector(self._action.Eval(context))

    def _calc_action(self, context, output):
        if self.period is not None and not self._on_tick(context.get_time()):
            output.SetFromVector(context.get_discrete_state(self._held).value())
            return
        output.SetFromVector(self.act(self.observation(context)))
