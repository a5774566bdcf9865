"""The Gymnasium env `ferl_drake/RangerMax-v0`: the FERL diagram stepped at the paper's 0.01 s."""

from __future__ import annotations

import collections
import functools
import math
from pathlib import Path

import gymnasium as gym
import numpy as np

from ferl_drake.contacts import FootContacts
from ferl_drake.control.feedforward import CONTROL_PERIOD, FeedforwardParams
from ferl_drake.control.observation import OBS, OBS_DIM, checked_speed_cap, fell, upright_reward
from ferl_drake.diagram import ActionScale, build_diagram, get_case, trained_setting
from ferl_drake.domain import DomainApplier, DomainOptions
from ferl_drake.model import PlantOptions, add_ranger_max, standing_positions

_VX, _KP = OBS["v_x"], OBS["k_p"]  # read on the hot path

# Envs of one process with the same settings share one diagram, each with its own context:
# Drake systems keep all state in the context, one diagram's data in the caches instead of
# n is ~8 % of a step with 8 envs in a process, and building none saves time and memory when
# envs are made and closed over and over (docs/reliability.md). The last few settings stay.
_DIAGRAMS: collections.OrderedDict = collections.OrderedDict()
_KEEP_DIAGRAMS = 4


def _shared_diagram(case, plant_options, feedforward, action_scale, model_path):
    path = Path(model_path)
    key = (case, plant_options, feedforward, action_scale, str(path.resolve()),
           path.stat().st_mtime_ns if path.is_file() else None)
    fd = _DIAGRAMS.pop(key, None)
    if fd is None:
        fd = build_diagram(case, plant_options=plant_options, feedforward=feedforward,
                           action_scale=action_scale, model_path=model_path,
                           control_period=CONTROL_PERIOD)
    _DIAGRAMS[key] = fd  # the most recent last
    while len(_DIAGRAMS) > _KEEP_DIAGRAMS:
        _DIAGRAMS.popitem(last=False)
    return fd


class DiagramEnv(gym.Env):
    """What an env over a FERL diagram shows of it (RangerMaxEnv, robot_env.RobotEnv)."""

    @property
    def start_height(self) -> float:
        """The base height this episode started at (falls are measured from it)."""
        return self._z0

    @property
    def context(self):
        """The diagram's root context (the env's whole state)."""
        return self._context

    @property
    def plant_context(self):
        return self._plant_context

    def _set_forces(self, t: float) -> None:
        """The episode's push at time t on the diagram's applied-force input (fixed only
        once a push is asked for)."""
        forces = self._domain.push_forces(self._episode_domain, t)
        if self._forces is None:
            self._forces = self._domain.force_port.FixValue(self._context, forces)
        else:
            self._forces.GetMutableData().set_value(forces)

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 100}

    def _init_render(self, render_mode, render_size) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or "
                             f"None, got {render_mode!r}")
        if not (isinstance(render_size, (tuple, list)) and len(render_size) == 2 and all(
                isinstance(v, int) and 16 <= v <= 4096 for v in render_size)):
            raise ValueError(f"render_size must be (width, height) in 16..4096 pixels, got "
                             f"{render_size!r}")
        self.render_mode, self.render_size = render_mode, tuple(render_size)
        self._renderer = self.viewer = None

    def render(self):
        """The frame of the current state (rgb_array), or an update of the Meshcat view
        (human); None without a render_mode (gymnasium's convention). Drawn by a visual-only
        copy of the model: the simulated diagram is the same with or without it."""
        if self.render_mode is None:
            return None
        q = self.plant.GetPositions(self._plant_context)
        add_plant, base, height = self._render_scene()
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                from ferl_drake.gait.render import Renderer

                self._renderer = Renderer(*self.render_size, add_plant=add_plant)
            return self._renderer.render_following(q, base, height)
        if self.viewer is None:
            from ferl_drake.gait.render import Viewer

            self.viewer = Viewer(add_plant=add_plant)
        self.viewer.show(q)
        return None

    def _restart(self, episode_domain: DomainOptions) -> None:
        """The context back to time 0 and its defaults, then the episode's domain (masses,
        friction, a push) applied."""
        self._context.SetTimeStateAndParametersFrom(self._default_context)
        self._episode_domain = episode_domain
        if episode_domain != DomainOptions():
            self._domain.apply(self._context, episode_domain)
        if episode_domain.push is not None or self._forces is not None:
            self._set_forces(0.0)

    def _begin_episode(self):
        """Reset's last part, the state set: a zero action, the simulator initialized at
        step 0, and the first observation and info (gymnasium's return of reset)."""
        a = np.zeros(self.action_space.shape)
        self._action.GetMutableData().get_mutable_value().SetFromVector(a)
        self._simulator.Initialize()
        self._steps = 0
        self._obs, values = self._observation()
        self._last_info = self._info(values, a)
        if self.render_mode == "human":
            self.render()
        return self._obs.copy(), dict(self._last_info)

    def _reset_options(self, options, keys: tuple[str, ...]):
        """Checks reset's options: ([the option of each key, or None], the episode's domain,
        the joint-angle noise); anything else is an error naming what is known."""
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be a mapping, got {type(options).__name__}")
        options = dict(options or {})
        picked = [options.pop(k, None) for k in keys]
        domain = DomainOptions.coerce(options.pop("domain", self.domain))
        noise = options.pop("init_noise", self.init_noise)
        if isinstance(noise, bool) or not (isinstance(noise, (int, float, np.floating))
                                           and 0 <= noise <= 0.5):
            raise ValueError(f"reset option init_noise must be a number in [0, 0.5] rad, got "
                             f"{noise!r}")
        if options:
            raise ValueError(f"unknown reset options {sorted(map(str, options))}; known: "
                             f"{', '.join([*keys, 'init_noise', 'domain'])}")
        return picked, domain, float(noise)

    def step(self, action):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=float)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape} for case "
                             f"{self.case.name!r}, got {a.shape}")
        # One reduction on the hot path; the element-wise test only when it fails.
        if not math.isfinite(a.sum()) and not np.isfinite(a).all():
            raise ValueError(f"action contains NaN or inf: {a}")
        # The diagram's Saturation clips to [-1, 1] (in C++).
        self._action.GetMutableData().get_mutable_value().SetFromVector(a)
        if self._forces is not None:
            self._set_forces(self._steps * CONTROL_PERIOD)
        self._steps += 1
        sim_error = None
        try:
            self._simulator.AdvanceTo(self._steps * CONTROL_PERIOD)
            obs, values = self._observation()
            if not math.isfinite(math.fsum(values)):
                sim_error = "non-finite state after the step"
        except RuntimeError as e:  # e.g. the contact solver failed to converge
            sim_error = f"{type(e).__name__}: {e}"
        if sim_error is not None:
            # Diverged: end the episode as a truncation, keep the last finite observation.
            info = dict(self._last_info, sim_error=sim_error)
            return self._obs.copy(), 0.0, False, True, info
        self._obs = obs
        info = self._last_info = self._info(values, a)
        terminated = self._terminated(values)
        truncated = (not terminated) and self._steps >= self.max_episode_steps
        if self.render_mode == "human":
            self.render()
        return obs, self._reward(values), terminated, truncated, dict(info)


class RangerMaxEnv(DiagramEnv):
    """Ranger Max under FERL control; one step = one 0.01 s control period.

    ``case``: "rl" (8 actions, no feedforward), "ferl_fixed" (8, T_step 0.4 s) or
    "ferl_varied" (9, the last sets T_step in ActionScale.t_step_range). Actions in [−1, 1]
    (clipped) are scaled by ``action_scale`` (an ActionScale, or its ``to_dict()`` mapping;
    None: the case's default, ``ActionScale.for_case``) and added to the feedforward angles.

    ``setting``: a ferl_drake.setting.Setting (case, model, feedforward, action scale, plant,
    domain) — the env it describes; an argument given beside it replaces that field.

    ``policy``: a policy file (or PolicyFile, or a policy's name in the manifest): the env is
    then the one it was trained in (its stored Setting) — its
    case, action scale, robot model, feedforward and plant options come from the file (a
    different ``case`` or ``action_scale`` given too is a ValueError; a ``model_path`` or
    ``plant_options`` given replaces the file's: a sim-to-sim change), and
    ``policy_action(obs)`` is its deterministic action.

    ``terminated``: the torso dropped FALL_DROP (0.4 m) below its start height.
    ``truncated``: ``max_episode_steps`` reached (a time limit, not a failure), or the
    simulation diverged (``info["sim_error"]`` says how; the last finite observation is kept).

    Reset options: ``joint_angles`` (8 canonical start angles), ``init_noise`` (rad, uniform),
    ``first_lift`` ("left", the paper's, "right": the feedforward begins with the other leg's
    lift, the mirror image of the usual start, or "random": either, drawn from the episode's
    seed). ``first_lift`` given to the env is every episode's default (the robust setting's
    candidate J trains with "random"; a recorded ``start`` has its own lift).
    ``speed_cap`` (m/s; None or 0: the paper's reward): the reward counts v_x up to it
    (``upright_reward``), the robust setting's candidate L; the physics is unchanged.
    ``contact_info=False`` leaves the foot contact flags out of ``info`` (they cost ~6 % of a
    step; training does not need them).

    ``render_mode`` (gymnasium's render API): "rgb_array" — ``render()`` returns an (H, W, 3)
    uint8 frame (RenderEngineVtk, a camera following the robot from its left side, a striped
    ground; ``render_size`` = (width, height)), for ``gymnasium.wrappers.RecordVideo`` and
    SB3's ``VecVideoRecorder``; "human" — a live Meshcat view updated at every reset and step
    (its address: ``env.unwrapped.viewer.url``). Rendering uses a visual-only copy of the
    model: the simulated diagram, and so the physics, are the same with or without it.
    """

    def __init__(
        self,
        case: str | None = None,
        *,
        policy=None,
        setting=None,
        plant_options: PlantOptions | None = None,
        feedforward: FeedforwardParams | None = None,
        action_scale: ActionScale | dict | None = None,
        max_episode_steps: int = 1000,
        init_noise: float = 0.01,
        contact_info: bool = True,
        model_path: str | Path | None = None,
        domain: DomainOptions | dict | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 360),
        first_lift: str = "left",
        speed_cap: float | None = None,
    ):
        super().__init__()
        self._init_render(render_mode, render_size)
        self.policy = None
        if policy is not None:
            case, action_scale = self._fit_policy(policy, case, action_scale)
        elif setting is not None:  # a Setting: its fields unless one is given beside it
            from ferl_drake.resources import model_file

            case = case or setting.case
            action_scale = action_scale if action_scale is not None else setting.action_scale
            feedforward = feedforward or setting.feedforward
            plant_options = plant_options or setting.plant
            model_path = model_path or model_file(setting.model)
            domain = domain if domain is not None else setting.domain
            if setting.control_period != CONTROL_PERIOD:
                raise ValueError(f"the env steps at the control period {CONTROL_PERIOD} s; "
                                 f"the setting has {setting.control_period}")
        model_path, feedforward, plant_options = trained_setting(
            self.policy, model_path, feedforward, plant_options)
        case = case or "ferl_fixed"
        if action_scale is None:
            action_scale = ActionScale.for_case(get_case(case))
        elif not isinstance(action_scale, ActionScale):
            action_scale = ActionScale.from_dict(action_scale)
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        if not 0 <= init_noise <= 0.5:
            raise ValueError(f"init_noise must be in [0, 0.5] rad, got {init_noise}")
        self.fd = _shared_diagram(case, plant_options, feedforward, action_scale, model_path)
        self._model_path = model_path
        self.case = self.fd.case
        self.first_lift = self._checked_first_lift(first_lift)
        self.speed_cap = checked_speed_cap(speed_cap)
        self.max_episode_steps = int(max_episode_steps)
        self.init_noise = float(init_noise)
        self.contact_info = bool(contact_info)
        plant, diagram = self.fd.plant, self.fd.diagram
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.case.action_dim,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float64)

        self._context = diagram.CreateDefaultContext()
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        self._default_context = self._context.Clone()
        self._action = self.fd.action_input_port().FixValue(
            self._context, np.zeros(self.case.action_dim))
        self._simulator = self.fd.simulator(self._context)
        self._obs_port = self.fd.observation_with_height_port()
        self._obs_context = self._obs_port.get_system().GetMyContextFromRoot(self._context)
        self._contacts = FootContacts(plant)
        self._q_start = self.fd.start_positions()
        self._z0 = float(self._q_start[6])
        lo, hi = action_scale.t_step_range
        self._t_step_mid, self._t_step_half = (hi + lo) / 2, (hi - lo) / 2
        self._fixed_t_step = action_scale.fixed_t_step
        self._t_step_ramp = action_scale.t_step_ramp
        self._steps = 0
        self._obs = None
        self.domain = DomainOptions.coerce(domain)
        self._episode_domain = self.domain
        self._domain = DomainApplier(self.fd)
        self._forces = None  # the applied-force input, fixed only once a push is asked for

    def _fit_policy(self, policy, case, action_scale):
        """(case, action scale) the policy was trained with; a given one that differs is an
        error, not silently replaced."""
        from ferl_drake.control.policy import NeuralPolicy, PolicyFile

        pf = policy if isinstance(policy, PolicyFile) else PolicyFile.load(policy)
        trained_case = pf.default_case
        if case is not None and case != trained_case:
            raise ValueError(f"the policy was trained for case {trained_case!r}, not {case!r}")
        trained = ActionScale.from_dict(pf.action_scale) if pf.action_scale else \
            ActionScale.for_case(get_case(trained_case))
        if action_scale is not None:
            given = action_scale if isinstance(action_scale, ActionScale) else \
                ActionScale.from_dict(action_scale)
            if given != trained:
                raise ValueError(f"action_scale {given} differs from the {trained} the policy "
                                 f"was trained with")
        self.policy = pf
        self._policy_system = NeuralPolicy(pf)
        return trained_case, trained

    def policy_action(self, obs) -> np.ndarray:
        """The deterministic action of the policy given as ``policy=`` (as the diagram's
        NeuralPolicy computes it)."""
        if self.policy is None:
            raise RuntimeError("no policy: make the env with policy=FILE")
        return self._policy_system.act(np.asarray(obs, dtype=float)).astype(np.float32)

    # -- gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        (angles, start, first_lift), episode_domain, noise = self._reset_options(
            options, ("joint_angles", "start", "first_lift"))
        if start is not None and angles is not None:
            raise ValueError("reset options start and joint_angles exclude each other")
        if start is not None and first_lift is not None:
            raise ValueError("reset options start and first_lift exclude each other (a start "
                             "has its own k_p)")
        side = None if start is not None else (
            self.first_lift if first_lift is None else self._checked_first_lift(first_lift))
        plant = self.fd.plant
        if angles is None:
            q = self._q_start.copy()
        else:
            angles = np.asarray(angles, dtype=float)
            if angles.shape != (8,) or not np.all(np.isfinite(angles)):
                raise ValueError(f"reset option joint_angles must be 8 finite angles, got "
                                 f"{angles}")
            q = standing_positions(plant, self.fd.scene_graph, angles)
        self._restart(episode_domain)
        self.fd.feedforward.reset(self._context)
        q[self.fd.layout.q_joints] += self.np_random.uniform(-noise, noise, 8)
        if side == "random":  # drawn after the noise: a left-only env's episodes stay as they were
            side = "right" if self.np_random.random() < 0.5 else "left"
        if side == "right":  # state 2, the right lift, at the default's time and period
            _, t_p, t_step = self.fd.feedforward.machine.GetMyContextFromRoot(
                self._context).get_discrete_state_vector().value()
            self.fd.feedforward.set_phase(self._context, 2, float(t_p), float(t_step))
        plant.SetPositions(self._plant_context, q)
        self._z0 = float(q[6])
        if start is not None:  # a recorded state: falls still count from the stance height
            self._set_start(start)
        return self._begin_episode()

    def _terminated(self, values: list[float]) -> bool:
        return fell(values[OBS_DIM], self._z0)  # values[OBS_DIM]: the base height

    def _reward(self, values: list[float]) -> float:
        return upright_reward(*values[:4], values[_VX], self.speed_cap)

    def _checked_first_lift(self, side):
        if not (isinstance(side, str) and side in ("left", "right", "random")):
            raise ValueError(f"first_lift must be 'left', 'right' or 'random', got {side!r}")
        if side != "left" and not self.case.feedforward:
            raise ValueError(f"first_lift {side!r}: the {self.case.name} case has no "
                             "feedforward lift to start with")
        return side

    def _set_start(self, start) -> None:
        """Writes a recorded state (reset option ``start``: base_pose 7 — its x, y set to 0 —,
        base_velocity 6, joint_angles 8, joint_velocities 8, k_p, t_p, t_step) into the
        context."""
        if not isinstance(start, dict):
            raise ValueError(f"reset option start must be a mapping, got {type(start).__name__}")
        sizes = {"base_pose": 7, "base_velocity": 6, "joint_angles": 8, "joint_velocities": 8}
        known = {*sizes, "k_p", "t_p", "t_step"}
        if set(start) != known:
            raise ValueError(f"reset option start needs exactly {sorted(known)}, got "
                             f"{sorted(map(str, start))}")
        parts = {}
        for key, n in sizes.items():
            a = np.asarray(start[key], dtype=float)
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ValueError(f"reset option start: {key} must be {n} finite numbers")
            parts[key] = a
        k_p, t_p, t_step = start["k_p"], start["t_p"], start["t_step"]
        if not (isinstance(k_p, (int, np.integer)) and 0 <= k_p <= 3 and all(
                isinstance(x, (int, float, np.floating)) and math.isfinite(x)
                for x in (t_p, t_step)) and 0 <= t_p < 10 and 0.05 <= t_step <= 10):
            raise ValueError(f"reset option start: k_p must be 0..3, t_p in [0, 10) s and "
                             f"t_step in [0.05, 10] s, got {k_p!r}, {t_p!r}, {t_step!r}")
        quat = parts["base_pose"][:4]
        if abs(np.linalg.norm(quat) - 1.0) > 1e-6:
            raise ValueError("reset option start: the base quaternion must be a unit one")
        plant, layout = self.fd.plant, self.fd.layout
        q = plant.GetPositions(self._plant_context)
        v = np.zeros(plant.num_velocities())
        q[:7], q[4:6] = parts["base_pose"], 0.0
        q[layout.q_joints] = parts["joint_angles"]
        v[:6], v[layout.v_joints] = parts["base_velocity"], parts["joint_velocities"]
        plant.SetPositions(self._plant_context, q)
        plant.SetVelocities(self._plant_context, v)
        self.fd.feedforward.set_phase(self._context, int(k_p), float(t_p), float(t_step))
        self._z0 = float(self._q_start[6])

    @property
    def plant(self):
        return self.fd.plant

    def _render_scene(self):
        """(add_plant for gait.render, q index of the base's x, camera aim height)."""
        return functools.partial(add_ranger_max, model_path=self._model_path), 4, 0.65

    # -- helpers ------------------------------------------------------------------------------
    def _observation(self) -> tuple[np.ndarray, list[float]]:
        """The observation (a fresh array) and [obs; base height] as Python floats."""
        y = self._obs_port.Eval(self._obs_context)
        return y[:OBS_DIM], y.tolist()

    def _t_step(self, a) -> float:
        """T_step the action commands (ActionScale.matrix's last row, without the matmul;
        with a ramp, blended as diagram._add_t_step_ramp does at the tick the action took
        effect)."""
        if not self.case.varied_period:
            return self._fixed_t_step
        t_step = self._t_step_mid + self._t_step_half * min(max(float(a[8]), -1.0), 1.0)
        if self._t_step_ramp > 0:
            w = min((self._steps - 1) * CONTROL_PERIOD / self._t_step_ramp, 1.0)
            t_step = self._fixed_t_step + w * (t_step - self._fixed_t_step)
        return t_step

    def _info(self, values: list[float], a) -> dict:
        info = {
            "vx": values[_VX],
            "base_height": values[OBS_DIM],
            "t_step": self._t_step(a),
            "k_p": int(values[_KP]),
        }
        if self.contact_info:
            info["left_contact"], info["right_contact"] = self._contacts.flags(
                self._plant_context)
        return info

    # -- for scripts, benchmarks and analysis: the Drake objects behind the env ---------------
    @property
    def simulator(self):
        """The Simulator that steps the diagram (replaceable by a wrapper with ``AdvanceTo``
        and ``Initialize``, e.g. to time it)."""
        return self._simulator

    @simulator.setter
    def simulator(self, sim) -> None:
        self._simulator = sim

    @property
    def contacts(self):
        """The FootContacts reader the env's info uses."""
        return self._contacts

    def set_action(self, action) -> None:
        """Sets the diagram's action input without stepping (what step() does first)."""
        self._action.GetMutableData().get_mutable_value().SetFromVector(
            np.asarray(action, dtype=float))
