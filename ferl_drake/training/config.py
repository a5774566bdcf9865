"""The typed training config: the paper's Table 1 in ML-Agents keys, loaded strictly from YAML."""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path

import yaml

from ferl_drake.control.activations import TORCH_CLASSES
from ferl_drake.control.feedforward import CONTROL_PERIOD, FeedforwardParams
from ferl_drake.control.observation import checked_speed_cap
from ferl_drake.diagram import CASES, ActionScale
from ferl_drake.domain import Randomization, Starts
from ferl_drake.model import PlantOptions
from ferl_drake.resources import CURRENT_MODEL, model_file

# The per-case feedback range lives with the case (diagram.Case.default_joint_scale).
CASE_JOINT_SCALE = {name: case.default_joint_scale for name, case in CASES.items()}


# hyperparameters.ppo_loss: SB3's PPO loss, or ML-Agents' (the paper's trainer; training/fast.py)
PPO_LOSSES = ("sb3", "ml-agents")
# What ML-Agents' linear beta_schedule and epsilon_schedule decay to at max_steps (its PPO
# optimizer's DecayedValue floors; its learning rate's, 1e-10, is 0 here).
ML_AGENTS_FLOORS = {"beta": 1e-5, "epsilon": 0.1}


class ConfigError(ValueError):
    """A training config is malformed: unknown key, wrong type or impossible value."""


@dataclasses.dataclass(frozen=True)
class Hyperparameters:
    """Table 1 of the paper (ML-Agents names)."""

    batch_size: int = 2048  # PPO minibatch
    buffer_size: int = 20480  # transitions per update = n_steps * n_envs
    learning_rate: float = 3.0e-4
    learning_rate_schedule: str = "linear"  # "linear" (to 0 at max_steps) or "constant"
    beta: float = 0.005  # entropy coefficient
    epsilon: float = 0.2  # PPO clip range
    lambd: float = 0.95  # GAE lambda
    num_epoch: int = 3
    gamma: float = 0.99  # ML-Agents: reward_signals.extrinsic.gamma
    # Beyond Table 1: the weight of Yu et al.'s (2018) symmetry term in the PPO loss, 0 for
    # none (Ranger Max, fast path only; training/fast.py). The robust setting's candidate F.
    mirror_loss: float = 0.0
    # Beyond Table 1: the action noise annealed. 0: off, the learned state-independent std
    # (SB3's log_std, which stays near its initial value here: docs/falls.md, the action
    # noise). Else the std is fixed (not learned) at network_settings.init_action_std until
    # action_std_decay_start steps, then falls log-linearly to this at max_steps: the
    # robust setting's candidate M (docs/evaluation.md#the-robust-setting…).
    action_std_final: float = 0.0
    action_std_decay_start: int = 4_000_000
    # The PPO loss: "sb3" (SB3's, every run before the robust setting's candidate N: one
    # importance ratio, of the whole action, clipped; the entropy bonus on the entropy summed
    # over the action's dimensions) or "ml-agents" (ML-Agents' PPO, the paper's trainer: a
    # ratio per action dimension, each clipped; the surrogate and the bonus averaged over the
    # dimensions: at the rollout's policy 1/D of SB3's actor gradient). Fast path only.
    ppo_loss: str = "sb3"
    # ML-Agents' beta_schedule and epsilon_schedule: "constant" (SB3's; every run before
    # candidate N) or "linear": β to 1e-5 and ε to 0.1 at max_steps, ML-Agents' floors (its
    # PPO decays both so by default; docs/training.md#where-this-differs-from-ml-agents-and-why).
    beta_schedule: str = "constant"
    epsilon_schedule: str = "constant"
    # Adam's ε and the gradient-norm clip: SB3's PPO's (1e-5, 0.5; every run before the
    # robust setting's candidate O) or ML-Agents' (1e-8, and 0: no clip). Where the actor's
    # gradient is small against ε, Adam steps like SGD and ML-Agents' loss, 1/D of SB3's
    # gradient, steps 1/D as far (docs/training.md, Adam's ε and the 1/D step).
    adam_eps: float = 1e-5
    max_grad_norm: float = 0.5


@dataclasses.dataclass(frozen=True)
class NetworkSettings:
    normalize: bool = True  # running observation normalization (VecNormalize, no reward norm)
    hidden_units: int = 512
    num_layers: int = 3
    activation: str = "silu"  # ML-Agents' hidden activation is Swish (= SiLU)
    clip_obs: float = 5.0  # ML-Agents clamps normalized observations to ±5
    # ML-Agents samples N(μ, σ=1), clips to ±3 and divides by 3: its env sees σ ≈ 1/3 at the
    # start. SB3 clips N(μ, σ) to ±1 directly, so σ starts at 1/3 here for the same exploration.
    init_action_std: float = 0.333


@dataclasses.dataclass(frozen=True)
class EnvSettings:
    init_noise: float = 0.01
    max_episode_steps: int = 1000
    contact_info: bool = False  # training needs no contact flags; they cost ~6 % per step
    # rad at |a| = 1 for hip roll, hip pitch, knee, ankle (ActionScale.joint); empty: the
    # case's default (CASE_JOINT_SCALE). Saved in the exported policy file so the diagram
    # scales its actions the same way.
    joint_scale: tuple[float, float, float, float] = ()
    # The versioned robot model trained on (ferl_drake.resources.model_file): the current
    # version by default; ranger_max_v1 is the stiff soles of the first runs
    # (docs/stance_bounce.md); the alias "ranger_max" names the current version.
    model: str = CURRENT_MODEL
    # Another robot: a shipped robot spec's name (models/robots/<name>.yaml, e.g. "quadruped")
    # or a spec file's path (docs/robots.md). Empty: Ranger Max. A spec holds its own model,
    # feedforward and joint scales, so model, joint_scale and the feedforward section stay
    # at their defaults with it.
    robot: str = ""
    # s, ferl_varied only: T_step blended from the fixed period to the policy's over each
    # episode's first seconds (ActionScale.t_step_ramp; the robust setting's candidate D).
    # 0: off, the paper's.
    t_step_ramp: float = ActionScale.t_step_ramp
    # s: the plant's discrete step (PlantOptions.time_step); the control period (0.01 s)
    # stays, so it must divide it. The paper's simulation steps at the control period; a
    # finer step is the robust setting's candidate G (docs/falls.md#the-plant-step). Saved in
    # the exported policy file, so the env and diagrams step the policy's own plant.
    plant_step: float = PlantOptions.time_step
    # s: the training envs' plant steps, dealt over them in turn (env i at
    # plant_steps[i mod len]), each dividing the control period; empty: every env at
    # plant_step. The policy file keeps plant_step, the plant it is judged in: training across
    # steps is the robust setting's candidate I, after G's policy fell in a coarser plant
    # (docs/evaluation.md#the-robust-setting…).
    plant_steps: tuple[float, ...] = ()
    # The training envs' foot–ground μ (PlantOptions.effective_friction), dealt over them in
    # turn as plant_steps are (env i at frictions[i mod len]); empty: the model's own μ (1.0).
    # The policy file keeps the nominal plant, the one it is judged in: training across
    # frictions is the robust setting's candidate K (docs/evaluation.md#the-robust-setting…).
    # Ranger Max's: a μ below 2 is one its soles (μ 1.0) and a ground can combine to.
    frictions: tuple[float, ...] = ()
    # Which leg's lift each training episode starts with: "left" (the paper's, every
    # episode), "right" or "random" (either, from the episode's seed: the robust setting's
    # candidate J, docs/falls.md#which-lift-first-2026-12-24). A FERL case's, Ranger Max's.
    first_lift: str = "left"
    # The floating base's quaternion renormalized after every plant step (PlantOptions.
    # unit_quaternion; docs/evaluation.md#the-unit-quaternion…). False trains in the drifting
    # physics every run before 2026-12-16 trained in (Drake #14800), kept for the seed-spread
    # diagnostic (docs/evaluation.md#the-seed-spread…); its policy file records it, so it is
    # run as trained and never counted as trained mended.
    unit_quaternion: bool = PlantOptions.unit_quaternion
    # m/s: the reward counts v_x up to this (control.observation.upright_reward); 0: the
    # paper's uncapped v_x. Training only (a policy runs the same without it): the robust
    # setting's candidate L (docs/evaluation.md#the-robust-setting…).
    speed_cap: float = 0.0


_FF = FeedforwardParams()


def _divides(step: float) -> bool:
    """A plant step the control period holds a whole number of (and at least 1e-6 s)."""
    return (math.isfinite(step) and 1e-6 <= step <= CONTROL_PERIOD
            and abs(CONTROL_PERIOD / step - round(CONTROL_PERIOD / step)) < 1e-9)


@dataclasses.dataclass(frozen=True)
class FeedforwardSettings:
    """The stepping feedforward (control.feedforward.FeedforwardParams, whose defaults these
    are): θ1 and θ2 of hip pitch, knee and ankle (rad), and each double stance as a fraction of
    T_step. Saved in the exported policy file, so diagrams step the policy's feedforward."""

    theta_down: tuple[float, float, float] = _FF.theta_down
    theta_up: tuple[float, float, float] = _FF.theta_up
    double_stance_fraction: float = _FF.double_stance_fraction

    def params(self) -> FeedforwardParams:
        return FeedforwardParams(theta_down=tuple(self.theta_down),
                                 theta_up=tuple(self.theta_up),
                                 double_stance_fraction=self.double_stance_fraction)


@dataclasses.dataclass(frozen=True)
class Runtime:
    n_envs: int = 16
    env_processes: int = 2  # processes stepping envs, this one included (1: all in-process)
    torch_threads: int = 2  # for the PPO update; rollouts infer on 1 thread
    # Actor-only inference in the rollout loop, values batched after it, envs in workers only
    # (training/fast.py); false: SB3's own PPO loop with envs in this process too.
    fast_path: bool = True
    # fp32 | bf16 | bf16-actor | auto (bf16-actor where the CPU has native bf16, else fp32);
    # fp32 by default: bf16 learned less in the learning check (docs/PERFORMANCE.md)
    precision: str = "fp32"
    # Fast path: steps the env workers run between two syncs with the trainer; 1 = SB3's
    # per-step normalization statistics exactly (training/fast.py).
    sync_steps: int = 64
    checkpoint_interval: int = 409_600  # env steps between checkpoints (20 updates)
    keep_checkpoints: int = 3
    # checkpoints at multiples of this are never pruned, beside the milestones the claims name
    # (checkpoint.milestone_steps, always kept)
    keep_every: int = 2_457_600


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    case: str = "ferl_varied"
    max_steps: int = 8_000_000
    seed: int = 0
    hyperparameters: Hyperparameters = Hyperparameters()
    network_settings: NetworkSettings = NetworkSettings()
    env: EnvSettings = EnvSettings()
    feedforward: FeedforwardSettings = FeedforwardSettings()
    # Domain randomization (ferl_drake.domain.Randomization: masses, pushes), drawn at each
    # training reset; all zero by default, the paper's setting.
    randomization: Randomization = Randomization()
    # Starts along recorded gaits (ferl_drake.domain.Starts), none by default.
    starts: Starts = Starts()
    runtime: Runtime = Runtime()

    def __post_init__(self):
        h, r, n = self.hyperparameters, self.runtime, self.network_settings
        e = self.env
        first = [  # checked before the others: those divide by these
            (r.n_envs >= 1, f"runtime.n_envs must be >= 1, got {r.n_envs}"),
            (math.isfinite(e.plant_step) and e.plant_step >= 1e-6,  # the divide check's floor
             f"env.plant_step must be a positive number of seconds (≥ 1e-6), got "
             f"{e.plant_step!r}"),
        ]
        for ok, msg in first:
            if not ok:
                raise ConfigError(msg)
        checks = [
            (self.case in CASES, f"case must be one of {sorted(CASES)}, got {self.case!r}"),
            (self.max_steps > 0, f"max_steps must be positive, got {self.max_steps}"),
            (0 <= self.seed < 2**31, f"seed must be in 0..2**31-1, got {self.seed}"),
            (e.max_episode_steps >= 1,
             f"env.max_episode_steps must be >= 1, got {e.max_episode_steps}"),
            (0 <= e.init_noise <= 0.5,
             f"env.init_noise must be in [0, 0.5] rad, got {e.init_noise}"),
            (h.buffer_size % r.n_envs == 0,
             f"hyperparameters.buffer_size ({h.buffer_size}) must be a multiple of "
             f"runtime.n_envs ({r.n_envs})"),
            (h.buffer_size >= r.n_envs,
             f"hyperparameters.buffer_size must be >= runtime.n_envs, got {h.buffer_size}"),
            (0 < h.batch_size <= h.buffer_size,
             f"hyperparameters.batch_size must be in 1..buffer_size, got {h.batch_size}"),
            (h.learning_rate_schedule in ("linear", "constant"),
             "hyperparameters.learning_rate_schedule must be 'linear' or 'constant'"),
            (h.learning_rate > 0,
             f"hyperparameters.learning_rate must be > 0, got {h.learning_rate}"),
            (h.num_epoch > 0, f"hyperparameters.num_epoch must be > 0, got {h.num_epoch}"),
            (0 < h.gamma <= 1, f"hyperparameters.gamma must be in (0, 1], got {h.gamma}"),
            (0 <= h.lambd <= 1, f"hyperparameters.lambd must be in [0, 1], got {h.lambd}"),
            (h.epsilon > 0, f"hyperparameters.epsilon must be > 0, got {h.epsilon}"),
            (h.beta >= 0, f"hyperparameters.beta must be >= 0, got {h.beta}"),
            (n.activation in TORCH_CLASSES,
             f"network_settings.activation must be {'/'.join(TORCH_CLASSES)}, got "
             f"{n.activation!r}"),
            (n.hidden_units > 0 and n.num_layers > 0,
             f"network_settings.hidden_units and num_layers must be positive, got "
             f"{n.hidden_units} and {n.num_layers}"),
            (n.init_action_std > 0, "network_settings.init_action_std must be positive"),
            (1 <= r.env_processes <= r.n_envs,
             f"runtime.env_processes must be in 1..n_envs, got {r.env_processes}"),
            (r.torch_threads >= 1, f"runtime.torch_threads must be >= 1, got {r.torch_threads}"),
            (r.sync_steps >= 1, f"runtime.sync_steps must be >= 1, got {r.sync_steps}"),
            (r.precision in ("auto", "fp32", "bf16", "bf16-actor"),
             f"runtime.precision must be auto, fp32, bf16 or bf16-actor, got "
             f"{r.precision!r}"),
            (all(v > 0 for v in self.env.joint_scale),
             f"env.joint_scale must be 4 positive numbers, got {list(self.env.joint_scale)}"),
            (r.checkpoint_interval > 0,
             f"runtime.checkpoint_interval must be positive, got {r.checkpoint_interval}"),
            (r.keep_checkpoints >= 1 and r.keep_every >= 0,
             "runtime.keep_checkpoints must be >= 1 and runtime.keep_every >= 0"),
            (n.clip_obs > 0, f"network_settings.clip_obs must be positive, got {n.clip_obs}"),
            (0 <= e.t_step_ramp <= 60,
             f"env.t_step_ramp must be in [0, 60] s, got {e.t_step_ramp}"),
            (e.t_step_ramp == 0 or self.case == "ferl_varied",
             f"env.t_step_ramp ramps the policy's period: ferl_varied only, not {self.case}"),
            (_divides(e.plant_step),
             f"env.plant_step must divide the control period {CONTROL_PERIOD} s (0.01, 0.005, "
             f"0.0025, …), got {e.plant_step}"),
            (all(_divides(x) for x in e.plant_steps),
             f"env.plant_steps must be steps that divide the control period {CONTROL_PERIOD} s "
             f"(0.01, 0.005, 0.0025, …), got {list(e.plant_steps)}"),
            (len(e.plant_steps) <= r.n_envs,
             f"env.plant_steps has {len(e.plant_steps)} steps for {r.n_envs} envs "
             "(runtime.n_envs): every step needs an env"),
            (all(math.isfinite(x) and 0 < x < 2 for x in e.frictions),
             f"env.frictions must be foot–ground μ in (0, 2), got {list(e.frictions)}"),
            (len(e.frictions) <= r.n_envs,
             f"env.frictions has {len(e.frictions)} values for {r.n_envs} envs "
             "(runtime.n_envs): every value needs an env"),
            (not (e.frictions and e.robot),
             "env.frictions is Ranger Max's (its soles' μ); a spec robot takes none"),
            (e.first_lift in ("left", "right", "random"),
             f"env.first_lift must be left, right or random, got {e.first_lift!r}"),
            (e.first_lift == "left" or self.case != "rl",
             "env.first_lift: the rl case has no feedforward lift to start with"),
            (e.first_lift == "left" or not e.robot,
             "env.first_lift is Ranger Max's; leave it at left with env.robot"),
            (math.isfinite(h.action_std_final)
             and (h.action_std_final == 0 or 0 < h.action_std_final <= n.init_action_std),
             f"hyperparameters.action_std_final must be 0 (off) or in (0, "
             f"network_settings.init_action_std = {n.init_action_std}], got "
             f"{h.action_std_final}"),
            (not h.action_std_final or 0 <= h.action_std_decay_start < self.max_steps,
             f"hyperparameters.action_std_decay_start must be in [0, max_steps), got "
             f"{h.action_std_decay_start}"),
            (h.ppo_loss in PPO_LOSSES,
             f"hyperparameters.ppo_loss must be one of {', '.join(PPO_LOSSES)}, got "
             f"{h.ppo_loss!r}"),
            (h.beta_schedule in ("linear", "constant")
             and h.epsilon_schedule in ("linear", "constant"),
             "hyperparameters.beta_schedule and epsilon_schedule must be 'linear' or "
             "'constant'"),
            (h.beta_schedule == "constant" or h.beta >= ML_AGENTS_FLOORS["beta"],
             f"hyperparameters.beta_schedule linear decays beta to "
             f"{ML_AGENTS_FLOORS['beta']:g}: beta must be at least that, got {h.beta}"),
            (h.epsilon_schedule == "constant" or h.epsilon >= ML_AGENTS_FLOORS["epsilon"],
             f"hyperparameters.epsilon_schedule linear decays epsilon to "
             f"{ML_AGENTS_FLOORS['epsilon']:g}: epsilon must be at least that, got "
             f"{h.epsilon}"),
            ((h.ppo_loss == "sb3" and h.beta_schedule == "constant") or r.fast_path,
             "hyperparameters.ppo_loss ml-agents and beta_schedule linear need the fast path "
             "(runtime.fast_path: true)"),
            (math.isfinite(h.adam_eps) and 0 < h.adam_eps <= 1e-3,
             f"hyperparameters.adam_eps must be in (0, 1e-3], got {h.adam_eps}"),
            (math.isfinite(h.max_grad_norm) and h.max_grad_norm >= 0,
             f"hyperparameters.max_grad_norm must be >= 0 (0: no clip), got "
             f"{h.max_grad_norm}"),
            (h.mirror_loss >= 0,
             f"hyperparameters.mirror_loss must be >= 0, got {h.mirror_loss}"),
            (not h.mirror_loss or r.fast_path,
             "hyperparameters.mirror_loss needs the fast path (runtime.fast_path: true)"),
            (not h.mirror_loss or not e.robot,
             "hyperparameters.mirror_loss knows Ranger Max's mirror only; leave it at 0 "
             "with env.robot"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ConfigError(msg)
        try:
            checked_speed_cap(e.speed_cap)  # the envs' own check: one home for its range
        except ValueError as err:
            raise ConfigError(f"env.{err}") from None
        try:
            model_file(e.model)
        except (ValueError, FileNotFoundError) as err:
            raise ConfigError(f"env.model: {err}") from None
        if self.starts.active:
            if e.robot:
                raise ConfigError("starts are Ranger Max's recorded states; leave them off "
                                  "with env.robot")
            try:
                self.starts.states()
            except ValueError as err:
                raise ConfigError(str(err)) from None
        if e.robot:
            given = [k for k, v in (("env.model", e.model != CURRENT_MODEL),
                                    ("env.joint_scale", bool(e.joint_scale)),
                                    ("env.t_step_ramp", e.t_step_ramp != 0),
                                    ("feedforward", self.feedforward != FeedforwardSettings()))
                     if v]
            if given:
                raise ConfigError(f"env.robot {e.robot!r} brings its own model, joint scales "
                                  f"and feedforward: leave {given} at their defaults (edit "
                                  f"the spec instead)")
            self.robot_spec()  # a ConfigError naming the spec's problem
        try:
            self.feedforward.params()
        except ValueError as err:
            raise ConfigError(f"feedforward: {err}") from None

    def action_std(self, steps: int) -> float | None:
        """The annealed action noise's std for a rollout starting at `steps` (None: off, the
        learned std): init_action_std until action_std_decay_start, then log-linear to
        action_std_final at max_steps."""
        h, n = self.hyperparameters, self.network_settings
        if not h.action_std_final:
            return None
        start = h.action_std_decay_start
        frac = min(1.0, max(0.0, (steps - start) / (self.max_steps - start)))
        return float(n.init_action_std * (h.action_std_final / n.init_action_std) ** frac)

    @property
    def joint_scale(self) -> tuple[float, float, float, float]:
        """env.joint_scale, or the case's default when it is empty."""
        return tuple(self.env.joint_scale) or CASE_JOINT_SCALE[self.case]

    def robot_spec(self):
        """The RobotSpec of env.robot (None for Ranger Max): a shipped spec's name, else a
        path."""
        from ferl_drake.resources import find_robot_spec
        from ferl_drake.robot import SpecError, check

        if not self.env.robot:
            return None
        try:
            spec = find_robot_spec(self.env.robot)
            check(spec)
        except SpecError as err:
            raise ConfigError(f"env.robot: {err}") from None
        return spec

    def action_scale(self):
        """The ActionScale this config trains with: its joint scales and T_step ramp."""
        return ActionScale(joint=self.joint_scale, t_step_ramp=float(self.env.t_step_ramp))

    def plant_options(self) -> PlantOptions:
        """The plant this config trains in and its policy is judged in: the defaults with its
        plant step and quaternion."""
        return PlantOptions(time_step=float(self.env.plant_step),
                            unit_quaternion=self.env.unit_quaternion)

    def env_plant_options(self) -> list[PlantOptions]:
        """Each training env's plant: env.plant_steps and env.frictions each dealt over the
        envs in turn, else plant_options() for all."""
        steps = self.env.plant_steps or (self.env.plant_step,)
        mus = tuple(map(float, self.env.frictions)) or (None,)
        nominal = self.plant_options()  # what the envs share; each deals its step and μ
        return [dataclasses.replace(nominal, time_step=float(steps[i % len(steps)]),
                                    effective_friction=mus[i % len(mus)])
                for i in range(self.runtime.n_envs)]

    def setting(self):
        """The Setting this config trains in (ferl_drake.setting): what the policy file stores."""
        from ferl_drake.setting import Setting

        return Setting(case=self.case, model=self.env.model, feedforward=self.feedforward.params(),
                       action_scale=self.action_scale(), plant=self.plant_options())

    @property
    def n_steps(self) -> int:
        """Steps per env per update (SB3's n_steps)."""
        return self.hyperparameters.buffer_size // self.runtime.n_envs

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def replace(self, **changes) -> "TrainConfig":
        """A copy with dotted keys replaced, e.g. replace(**{"runtime.n_envs": 4})."""
        d = self.to_dict()
        for key, value in changes.items():
            node = d
            *parents, leaf = str(key).split(".")
            for p in parents:
                node = node.get(p) if isinstance(node, dict) else None
                if not isinstance(node, dict):
                    break
            if not isinstance(node, dict) or leaf not in node:
                raise ConfigError(f"unknown config key {key!r}")
            if isinstance(node[leaf], dict):
                raise ConfigError(f"config key {key!r} is a section; set one of its keys: "
                                  f"{sorted(node[leaf])}")
            node[leaf] = value
        return from_dict(d)


def _coerce(value, typ, where: str):
    if typing.get_origin(typ) is tuple:
        items = typing.get_args(typ)
        if len(items) == 2 and items[1] is Ellipsis:  # tuple[X, ...]: a list of any length
            if not isinstance(value, (list, tuple)) or len(value) > 64:
                raise ConfigError(f"{where} must be a list (at most 64 items), got "
                                  f"{value!r}"[:300])
            return tuple(_coerce(v, items[0], f"{where}[{i}]") for i, v in enumerate(value))
        if not isinstance(value, (list, tuple)) or len(value) not in (0, len(items)):
            raise ConfigError(f"{where} must be a list of {len(items)} numbers (or [] for the "
                              f"default), got {value!r}")
        return tuple(_coerce(v, t, f"{where}[{i}]") for i, (v, t) in enumerate(zip(value, items)))
    if typ is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}")
        return value
    if typ is int:
        if isinstance(value, bool):
            raise ConfigError(f"{where} must be an integer, got {value!r}")
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                raise ConfigError(f"{where} must be a number, got {value!r}") from None
        if isinstance(value, float):
            if not (math.isfinite(value) and value == int(value)):
                raise ConfigError(f"{where} must be a whole number, got {value!r}")
            value = int(value)
        if not isinstance(value, int):
            raise ConfigError(f"{where} must be an integer, got {value!r}")
        return value
    if typ is float:
        if isinstance(value, bool):
            raise ConfigError(f"{where} must be a number, got {value!r}")
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{where} must be a number, got {value!r}") from None
        if not math.isfinite(value):
            raise ConfigError(f"{where} must be finite, got {value!r}")
        return value
    if typ is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {value!r}")
        return value
    raise TypeError(typ)


# Keys a former version wrote: (the value that meant "off", why it is gone). A run or file
# written then still loads where the key is off; on, it names its successor.
RETIRED = {"hyperparameters.mirror_augmentation": (
    False, "was replaced by hyperparameters.mirror_loss (its importance ratios overflowed: "
           "docs/results.md#status)")}


def _build(cls, data, prefix: str):
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix or 'config'} must be a mapping, got {type(data).__name__}")
    for key in [k for k in data if f"{prefix}.{k}" in RETIRED]:
        off, why = RETIRED[f"{prefix}.{key}"]
        if data[key] is not off:
            raise ConfigError(f"{prefix}.{key} {why}")
        data = {k: v for k, v in data.items() if k != key}
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted((k for k in data if k not in fields), key=str)
    if unknown:
        where = f"{prefix}." if prefix else ""
        raise ConfigError(f"unknown config key {where}{unknown[0]!r}; known keys here: "
                          f"{sorted(fields)}")
    kwargs = {}
    for name, value in data.items():
        typ = hints[name]
        where = f"{prefix}.{name}" if prefix else name
        if dataclasses.is_dataclass(typ):
            kwargs[name] = _build(typ, value, where)
        else:
            kwargs[name] = _coerce(value, typ, where)
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except ValueError as e:  # a section's own check (e.g. Randomization's ranges)
        raise ConfigError(str(e)) from None


def from_dict(data: dict) -> TrainConfig:
    return _build(TrainConfig, data, "")


MAX_CONFIG_BYTES = 1 << 20  # a config is a page of text; anything larger is refused unread
MAX_YAML_DEPTH = 16  # nesting of mappings and lists (a config has 2 levels)


def load_config(path: str | Path) -> TrainConfig:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    if path.stat().st_size > MAX_CONFIG_BYTES:
        raise ConfigError(f"config file {path} is over {MAX_CONFIG_BYTES:,} bytes")
    return from_dict(parse_yaml(path.read_text(errors="replace"), f"config file {path}") or {})


def parse_yaml(text: str, where: str):
    """Plain YAML values (mappings, lists, scalars) with no aliases, no tags beyond the safe
    ones, unique hashable keys and a bounded depth: a ConfigError naming `where` otherwise."""
    if len(text) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{where} is over {MAX_CONFIG_BYTES:,} characters")
    try:
        return yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as e:
        first = str(e).replace("\n", " ")[:300]
        raise ConfigError(f"{where} is not valid YAML for a config: {first}") from None


class _StrictLoader(yaml.SafeLoader):
    """safe_load that also rejects a key given twice in one mapping (PyYAML keeps the last
    one silently, so an edited config could run with a setting its reader never sees), keys
    that are not scalars, aliases (an alias bomb expands a 1 KB file into gigabytes) and
    nesting deeper than MAX_YAML_DEPTH (the composer recurses)."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.events.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, "aliases (*name) are not allowed",
                                              event.start_mark)
        self._depth = getattr(self, "_depth", 0) + 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, f"nested deeper than {MAX_YAML_DEPTH} levels",
                    self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise yaml.constructor.ConstructorError(
                    None, None, "a key must be a plain name or number", key_node.start_mark)
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def save_config(config: TrainConfig, path: str | Path) -> None:
    from ferl_drake import atomic

    atomic.write_text(path, yaml.safe_dump(config.to_dict(), sort_keys=False))
