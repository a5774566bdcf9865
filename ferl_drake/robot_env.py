"""The Gymnasium env `ferl_drake/Robot-v0`: any spec robot under FERL control, 0.01 s a step.

``gymnasium.make("ferl_drake/Robot-v0", spec=SPEC_OR_YAML, case="ferl_fixed")``. Built from a
``RobotSpec`` (ferl_drake.robot) by ferl_drake.robot_diagram; with ``RANGER_MAX`` it steps bit
for bit as ``ferl_drake/RangerMax-v0`` (tests/test_robot_env.py). What RangerMax-v0 adds on
top (rendering, ``ferl demo``, sim-to-sim variants) is Ranger Max's only.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from ferl_drake.contacts import FootContacts
from ferl_drake.control.observation import checked_speed_cap, rewarded_speed, rpy
from ferl_drake.domain import DomainApplier, DomainOptions
from ferl_drake.env import DiagramEnv
from ferl_drake.model import PlantOptions
from ferl_drake.resources import find_robot_spec
from ferl_drake.robot import RobotSpec
from ferl_drake.robot_diagram import build_robot_diagram, observation_names


class RobotEnv(DiagramEnv):
    """A legged robot from a spec; one step = one 0.01 s control period.

    :param spec: a RobotSpec, the path of its YAML file, or a shipped spec's name
        (``"quadruped"``, models/robots/)
    :param case: "rl" (one offset per joint, no feedforward), "ferl_fixed" (the feedforward at
        spec.fixed_t_step, the default) or "ferl_varied" (one more action: T_step in
        spec.t_step_range)
    :param policy: a policy file trained on a spec robot (``ferl train`` with ``env.robot``):
        the env is the one it was trained in (the spec it carries, its case and physics), and
        ``policy_action(obs)`` its deterministic action
    :param plant_options: the physics (PlantOptions; the PD gains are the spec's)
    :param joint_scale: rad at |a| = 1 per joint; None: the spec's for the case
    :param max_episode_steps: the time limit (``truncated``)
    :param init_noise: rad, uniform on every joint's start angle
    :param speed_cap: m/s, the forward_velocity term counts v_x up to it; None or 0: uncapped
        (RangerMax-v0's ``speed_cap``)

    ``terminated``: the base dropped spec.fall_drop below its start height, or a body of
    spec.terminate_on_contact touched the ground (``RobotDiagram.fall``). ``truncated``: the
    time limit, or a diverged simulation (``info["sim_error"]``). The reward is the spec's
    terms: alive 1, upright −w(|pitch| + |roll| + |yaw|), forward_velocity v_x (the paper's).
    ``info``: vx, base_height, t_step, k_p, ``contacts`` (one flag per foot, spec order) and
    ``<foot>_contact`` per foot. ``domain`` (and the reset option of that name): DomainOptions
    — link masses, the base body's mass (``torso_mass_scale``), pushes on the base body.
    ``render_mode`` "rgb_array" / "human" and ``render_size``: as RangerMax-v0's (a camera
    following the base body from the robot's left).
    """

    def __init__(self, spec: RobotSpec | str | Path | None = None,
                 case: str | None = None, *, policy=None,
                 plant_options: PlantOptions | None = None,
                 joint_scale: tuple[float, ...] | None = None,
                 max_episode_steps: int = 1000, init_noise: float = 0.01,
                 contact_info: bool = True, domain=None, render_mode: str | None = None,
                 render_size: tuple[int, int] = (480, 360), speed_cap: float | None = None):
        super().__init__()
        self._init_render(render_mode, render_size)
        self.policy = None
        if policy is not None:  # the robot, case and physics it was trained with
            spec, case, plant_options = self._fit_policy(policy, spec, case, plant_options)
        if spec is None:
            raise ValueError("RobotEnv needs a spec (a RobotSpec or its YAML file) or a policy")
        if not isinstance(spec, RobotSpec):
            spec = find_robot_spec(spec)
        case = case or "ferl_fixed"
        if not (isinstance(max_episode_steps, int) and max_episode_steps >= 1):
            raise ValueError(f"max_episode_steps must be an integer >= 1, got "
                             f"{max_episode_steps!r}")
        if not (isinstance(init_noise, (int, float)) and 0 <= init_noise <= 0.5):
            raise ValueError(f"init_noise must be in [0, 0.5] rad, got {init_noise!r}")
        self.spec_ = spec
        self.rd = build_robot_diagram(spec, case, plant_options=plant_options,
                                      joint_scale=joint_scale)
        self.case = self.rd.case
        self.max_episode_steps, self.init_noise = max_episode_steps, float(init_noise)
        self.contact_info = bool(contact_info)
        self.speed_cap = checked_speed_cap(speed_cap)
        self.obs_names = observation_names(spec)
        self._n_obs = spec.observation_size
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.rd.action_dim,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self._n_obs,), np.float64)
        diagram, plant = self.rd.diagram, self.rd.plant
        self._context = diagram.CreateDefaultContext()
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        self._default_context = self._context.Clone()
        self._action = diagram.GetInputPort("action").FixValue(
            self._context, np.zeros(self.rd.action_dim))
        self._simulator = self.rd.simulator(self._context)
        self._obs_port = diagram.GetSubsystemByName("observation").get_output_port()
        self._obs_context = self._obs_port.get_system().GetMyContextFromRoot(self._context)
        self._contacts = FootContacts(plant, spec.feet)
        self._q_start = self.rd.start_positions()
        self._q_base = self.rd.layout.q_base
        self._z0 = float(self._q_start[self._q_base + 6])
        # where the reward's inputs sit in [observation; height] (None: the part is not observed)
        self._quat = self._index("quat_w")
        self._vx = self._index("v_x")
        self._terms = set(spec.reward)
        lo, hi = spec.t_step_range
        self._t_mid, self._t_half = (hi + lo) / 2, (hi - lo) / 2
        self._steps, self._obs = 0, None
        # domain options (masses, pushes on the base body), as RangerMax-v0's
        self.domain = DomainOptions.coerce(domain)
        self._episode_domain = self.domain
        self._domain = DomainApplier(self.rd, base=spec.base_body)
        self._forces = None

    def _fit_policy(self, policy, spec, case, plant_options):
        from ferl_drake.control.policy import NeuralPolicy, PolicyFile, PolicyFileError

        pf = policy if isinstance(policy, PolicyFile) else PolicyFile.load(policy)
        trained = pf.robot_spec
        if trained is None:
            raise PolicyFileError("this policy was trained on Ranger Max: run it in "
                                  "ferl_drake/RangerMax-v0 (gymnasium.make(..., policy=...))")
        if spec is not None:
            given = spec if isinstance(spec, RobotSpec) else find_robot_spec(spec)
            if given != trained:
                raise ValueError(f"the policy was trained on the spec it carries "
                                 f"({trained.name!r}); a different spec was given")
        if case is not None and case != pf.case:
            raise ValueError(f"the policy was trained for case {pf.case!r}, not {case!r}")
        self.policy, self._policy_system = pf, NeuralPolicy(pf)
        return trained, pf.case, plant_options or pf.plant_options

    def policy_action(self, obs) -> np.ndarray:
        """The deterministic action of the policy given as ``policy=``."""
        if self.policy is None:
            raise RuntimeError("no policy: make the env with policy=FILE")
        return self._policy_system.act(np.asarray(obs, dtype=float)).astype(np.float32)

    def _index(self, name):
        return self.obs_names.index(name) if name in self.obs_names else None

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        (angles,), episode_domain, noise = self._reset_options(options, ("joint_angles",))
        n = len(self.spec_.joints)
        if angles is None:
            q = self._q_start.copy()
        else:
            angles = np.asarray(angles, dtype=float)
            if angles.shape != (n,) or not np.all(np.isfinite(angles)):
                raise ValueError(f"reset option joint_angles must be {n} finite angles, got "
                                 f"{angles}")
            q = self.rd.start_positions(angles)
        self._restart(episode_domain)
        self.rd.reset_feedforward(self._context)
        q[self.rd.layout.q_joints] += self.np_random.uniform(-noise, noise, n)
        self.rd.plant.SetPositions(self._plant_context, q)
        self._z0 = float(q[self._q_base + 6])
        return self._begin_episode()

    @property
    def plant(self):
        return self.rd.plant

    def _render_scene(self):
        from ferl_drake.robot_diagram import add_spec_plant

        spec = self.spec_
        return (lambda builder: add_spec_plant(builder, spec, PlantOptions())[:2],
                self._q_base + 4, 0.8 * self._z0)

    def _terminated(self, values) -> bool:
        return self.rd.fall(self._plant_context, self._z0, values[self._n_obs]) is not None

    def _reward(self, values) -> float:
        if self._quat is not None:
            quat = values[self._quat:self._quat + 4]
        else:  # the quaternion is not observed: read it from the plant
            quat = self.rd.plant.GetPositions(self._plant_context)[self._q_base:self._q_base + 4]
        r = 1.0 if "alive" in self._terms else 0.0
        if "upright" in self._terms:
            roll, pitch, yaw = rpy(*quat)
            r -= self.spec_.upright_weight * (abs(pitch) + abs(roll) + abs(yaw))
        if "forward_velocity" in self._terms:
            vx = self._base_vx(values)
            r += rewarded_speed(vx, self.speed_cap)
        return r

    def _base_vx(self, values) -> float:
        if self._vx is not None:
            return values[self._vx]
        v = self.rd.plant.GetVelocities(self._plant_context)
        return float(v[self.rd.layout.v_base + 3])

    def _observation(self):
        y = self._obs_port.Eval(self._obs_context)
        return y[:self._n_obs], y.tolist()

    def _info(self, values, a) -> dict:
        if self.case.varied_period:
            t_step = self._t_mid + self._t_half * min(max(float(a[-1]), -1.0), 1.0)
        else:
            t_step = self.spec_.fixed_t_step
        phase = self.rd.feedforward.GetMyContextFromRoot(self._context) \
            .get_discrete_state_vector().value()
        info = {"vx": self._base_vx(values), "base_height": values[self._n_obs],
                "t_step": t_step, "k_p": int(phase[0])}
        if self.contact_info:
            flags, info["body_contact"] = self._contacts.feet_and_body(self._plant_context)
            info["contacts"] = flags
            for foot, f in zip(self.spec_.feet, flags):
                info[f"{foot}_contact"] = f
        return info
