"""Any spec robot's FERL diagram: its plant, the spec's feedforward + feedback, Adder, built-in PD.

The same structure as ferl_drake.diagram's Ranger Max diagram (and, for ``RANGER_MAX``, the
same systems in the same order, so the two step bit for bit: tests/test_robot_env.py), built
from a ``RobotSpec`` instead of the Ranger Max constants::

    action ──> clip ──> scale ──offsets──> Adder ──> [q_d; 0] ──> plant (built-in PD)
                            └──T_step──> feedforward ──angles──┘
    plant state, feedforward phase ──> observation (the spec's parts) ; base height
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, HalfSpace, ProximityProperties
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    AffineSystem,
    Demultiplexer,
    MatrixGain,
    Multiplexer,
    Saturation,
)

from ferl_drake.diagram import Case, get_case
from ferl_drake.model import ModelError, PlantOptions, lowest_foot_point
from ferl_drake.robot import RobotSpec, SpecError, check, feedforward_system
from ferl_drake.simulation import FerlSimulator


@dataclasses.dataclass(frozen=True)
class SpecLayout:
    """Where the spec's parts sit in the plant state x = [q; v]."""

    q_joints: np.ndarray  # into q, spec joint order
    v_joints: np.ndarray  # into v
    q_base: int  # first of the base's 7 positions (quaternion wxyz, xyz)
    v_base: int  # first of the base's 6 velocities (angular, linear; world frame)
    nq: int
    nv: int
    actuated_joints: np.ndarray  # actuator k drives spec joint actuated_joints[k]

    @classmethod
    def of(cls, plant, spec: RobotSpec) -> "SpecLayout":
        q = np.array([plant.GetJointByName(n).position_start() for n in spec.joints])
        v = np.array([plant.GetJointByName(n).velocity_start() for n in spec.joints])
        order = [spec.joints.index(plant.get_joint_actuator(k).joint().name())
                 for k in plant.GetJointActuatorIndices()]
        base = plant.GetBodyByName(spec.base_body)
        return cls(q, v, base.floating_positions_start(), base.floating_velocities_start_in_v(),
                   plant.num_positions(), plant.num_velocities(), np.array(order))


def observation_names(spec: RobotSpec) -> list[str]:
    """The observation's entries in order (e.g. quat_w … v_z, q_<joint>, qd_<joint>, k_p, t_p)."""
    names = {"base_quaternion": ["quat_w", "quat_x", "quat_y", "quat_z"],
             "base_angular_velocity": ["omega_x", "omega_y", "omega_z"],
             "base_linear_velocity": ["v_x", "v_y", "v_z"],
             "joint_positions": [f"q_{j}" for j in spec.joints],
             "joint_velocities": [f"qd_{j}" for j in spec.joints],
             "phase": ["k_p", "t_p"]}
    return [n for part in spec.observation for n in names[part]]


def observation_map(layout: SpecLayout, spec: RobotSpec) -> np.ndarray:
    """D with [observation; base height] = D [x; phase], x = [q; v] the plant state."""
    nq, nx = layout.nq, layout.nq + layout.nv
    cols = {"base_quaternion": [layout.q_base + i for i in range(4)],
            "base_angular_velocity": [nq + layout.v_base + i for i in range(3)],
            "base_linear_velocity": [nq + layout.v_base + 3 + i for i in range(3)],
            "joint_positions": list(layout.q_joints),
            "joint_velocities": [nq + i for i in layout.v_joints],
            "phase": [nx, nx + 1]}
    rows = [c for part in spec.observation for c in cols[part]] + [layout.q_base + 6]
    D = np.zeros((len(rows), nx + 2))
    D[np.arange(len(rows)), rows] = 1.0
    return D


@dataclasses.dataclass
class RobotDiagram:
    diagram: Diagram
    plant: object
    scene_graph: object
    feedforward: object  # the spec's SymbolicVectorSystem (state k_p, t_p, T held)
    spec: RobotSpec
    case: Case
    layout: SpecLayout
    plant_options: PlantOptions
    joint_scale: tuple[float, ...]
    initial_phase: np.ndarray  # the feedforward's state at reset: first state, t 0, T
    # spec.terminate_on_contact's bodies (FootContacts), None when the spec names none
    ending_contacts: object = None

    @property
    def action_dim(self) -> int:
        return len(self.spec.joints) + (1 if self.case.varied_period else 0)

    def simulator(self, context=None) -> FerlSimulator:
        """Drake's simulator with the unit base quaternion (ferl_drake.simulation)."""
        return FerlSimulator(self.diagram, context, plant=self.plant,
                             renormalize=self.plant_options.unit_quaternion)

    def start_positions(self, joint_angles=None) -> np.ndarray:
        """The stance pose (or `joint_angles`), base upright at the origin and lowered until
        the lowest foot collision sphere touches the ground (z = 0)."""
        plant, spec, layout = self.plant, self.spec, self.layout
        context = plant.CreateDefaultContext()
        q = plant.GetPositions(context)
        q[layout.q_joints] = spec.stance if joint_angles is None else joint_angles
        q[layout.q_base + 6] = 0.0
        plant.SetPositions(context, q)
        q[layout.q_base + 6] = -lowest_foot_point(plant, self.scene_graph, context, spec.feet)
        return q

    def fall(self, plant_context, z0: float, z: float | None = None) -> str | None:
        """The spec's termination, the one rule of the env, record_robot and the return map:
        why the robot fell, or None. It fell when its base is more than spec.fall_drop below
        `z0` (its start height; `z`, the base height, is read from the plant if not given), or
        when a body of spec.terminate_on_contact touches the ground."""
        if z is None:
            z = self.plant.GetPositions(plant_context)[self.layout.q_base + 6]
        if z < z0 - self.spec.fall_drop:
            return f"the base dropped more than {self.spec.fall_drop} m"
        if self.ending_contacts is not None and self.ending_contacts.any_on_ground(plant_context):
            return f"one of {list(self.spec.terminate_on_contact)} touched the ground"
        return None

    def reset_feedforward(self, root_context) -> None:
        self.feedforward.GetMyMutableContextFromRoot(root_context).SetDiscreteState(
            self.initial_phase)


def add_spec_plant(builder, spec: RobotSpec, options: PlantOptions):
    """The spec's model on flat ground in a plant with the built-in PD on its joints (the
    spec's gains); (plant, scene_graph), finalized. The same registrations, in the same order,
    as model.add_ranger_max."""
    path = _model_path(spec)
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=options.time_step,
        discrete_contact_approximation=options.discrete_contact_approximation,
        contact_model="point"), builder)
    parser = Parser(plant)
    parser.SetStrictParsing()
    try:
        instances = parser.AddModels(str(path))
    except RuntimeError as e:
        raise ModelError(f"robot model {path} failed to parse: {e}") from None
    if len(instances) != 1:
        raise SpecError(f"{spec.name}: the model must hold one model instance, got "
                        f"{len(instances)}")
    ground = ProximityProperties()
    mu = options.ground_friction
    if options.effective_friction is not None:
        raise SpecError(f"{spec.name}: effective_friction is Ranger Max's (its soles' μ); "
                        f"give ground_friction")
    AddContactMaterial(friction=CoulombFriction(mu, mu), properties=ground)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), HalfSpace(),
                                    "ground", ground)
    plant.RegisterVisualGeometry(plant.world_body(), RigidTransform([300.0, 0.0, -0.05]),
                                 Box(660.0, 60.0, 0.1), "ground_visual",
                                 np.array([0.85, 0.85, 0.8, 1.0]))
    for name in spec.joints:
        plant.GetJointActuatorByName(name, instances[0]).set_controller_gains(
            PdControllerGains(p=spec.kp, d=spec.kd))
    extra = [plant.get_joint_actuator(k).joint().name() for k in plant.GetJointActuatorIndices()
             if plant.get_joint_actuator(k).joint().name() not in spec.joints]
    if extra:
        raise SpecError(f"{spec.name}: the model actuates joints the spec does not name: "
                        f"{extra}")
    plant.Finalize()
    return plant, scene_graph, instances[0]


def _model_path(spec: RobotSpec) -> Path:
    from ferl_drake.resources import model_file

    path = Path(spec.model)
    return path if path.suffix else model_file(spec.model)


def build_robot_diagram(spec: RobotSpec, case: str = "ferl_fixed", *,
                        plant_options: PlantOptions | None = None,
                        joint_scale: tuple[float, ...] | None = None,
                        control_period: float = 0.01, feedback=None) -> RobotDiagram:
    """The FERL diagram of any legged robot a spec describes, exporting the ``action`` input
    (|a| ≤ 1: one offset per joint, and T_step last in the varied case), the ``observation``
    and ``base_height`` outputs and the plant's ``applied_spatial_force`` input.

    With `feedback` (a PolicyFile of this robot, or any system with an ``observation`` input
    and an ``action`` output) the loop is closed inside the diagram: no ``action`` input; in
    the varied case an ActionLatch hands the feedforward the period the plant stepped with (as
    in ferl_drake.diagram).

    :param spec: the robot (checked against its model first: a SpecError names a bad field)
    :param case: "rl" (no feedforward), "ferl_fixed" (T = spec.fixed_t_step) or "ferl_varied"
        (T_step the last action, mapped onto spec.t_step_range)
    :param plant_options: the physics (time step, contact approximation, ground friction,
        unit quaternion); the PD gains are the spec's
    :param joint_scale: rad at |a| = 1 per joint; None: spec.joint_scale(case's feedforward)
    :param control_period: the feedforward's tick (s), a whole multiple of the plant step
    """
    check(spec)
    case_ = get_case(case)
    plant_options = plant_options or PlantOptions()
    ratio = control_period / plant_options.time_step
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(f"control_period {control_period} must be a whole multiple of the "
                         f"plant step {plant_options.time_step}")
    n = len(spec.joints)
    joint_scale = tuple(joint_scale or spec.joint_scale(case_.feedforward))
    if len(joint_scale) != n:
        raise SpecError(f"{spec.name}: joint_scale needs {n} values, got {len(joint_scale)}")
    builder = DiagramBuilder()
    plant, scene_graph, instance = add_spec_plant(builder, spec, plant_options)
    plant.set_name("plant")
    layout = SpecLayout.of(plant, spec)
    fixed = None if case_.varied_period else spec.fixed_t_step
    ff = builder.AddNamedSystem("feedforward", feedforward_system(
        spec, control_period, fixed, enabled=case_.feedforward))
    ff_out = builder.AddNamedSystem("feedforward_outputs", Demultiplexer([n, 2]))
    builder.Connect(ff.get_output_port(), ff_out.get_input_port())

    # action: clip → scale → [offsets; T_step]; offsets + feedforward angles → PD targets
    na = n + (1 if case_.varied_period else 0)
    D = np.zeros((n + 1, na))
    D[:n, :n] = np.diag(joint_scale)
    y0 = np.zeros(n + 1)
    if case_.varied_period:
        lo, hi = spec.t_step_range
        D[n, n], y0[n] = (hi - lo) / 2, (hi + lo) / 2
    else:
        y0[n] = spec.fixed_t_step
    scale = builder.AddNamedSystem("action_scale", AffineSystem(
        A=np.zeros((0, 0)), B=np.zeros((0, na)), f0=np.zeros(0), C=np.zeros((n + 1, 0)),
        D=D, y0=y0))
    clip = builder.AddNamedSystem("action_clip", Saturation(-np.ones(na), np.ones(na)))
    builder.Connect(clip.get_output_port(), scale.get_input_port())
    split = builder.AddNamedSystem("split", Demultiplexer([n, 1]))
    adder = builder.AddNamedSystem("adder", Adder(2, n))
    to_state = np.zeros((2 * n, n))
    to_state[np.arange(n), layout.actuated_joints] = 1.0
    desired = builder.AddNamedSystem("desired_state", MatrixGain(to_state))
    builder.Connect(scale.get_output_port(), split.get_input_port())
    builder.Connect(ff_out.get_output_port(0), adder.get_input_port(0))
    builder.Connect(split.get_output_port(0), adder.get_input_port(1))
    builder.Connect(adder.get_output_port(), desired.get_input_port())
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(instance))

    # observation (the spec's parts) and base height: one C++ system, one Eval per step
    obs_in = builder.AddNamedSystem("observation_input", Multiplexer(
        [layout.nq + layout.nv, 2]))
    D_obs = observation_map(layout, spec)
    obs = builder.AddNamedSystem("observation", AffineSystem(
        A=np.zeros((0, 0)), B=np.zeros((0, D_obs.shape[1])), f0=np.zeros(0),
        C=np.zeros((D_obs.shape[0], 0)), D=D_obs, y0=np.zeros(D_obs.shape[0])))
    obs_split = builder.AddNamedSystem("observation_split", Demultiplexer(
        [spec.observation_size, 1]))
    builder.Connect(plant.get_state_output_port(), obs_in.get_input_port(0))
    builder.Connect(ff_out.get_output_port(1), obs_in.get_input_port(1))
    builder.Connect(obs_in.get_output_port(), obs.get_input_port())
    builder.Connect(obs.get_output_port(), obs_split.get_input_port())
    builder.ExportOutput(obs_split.get_output_port(0), "observation")
    builder.ExportOutput(obs_split.get_output_port(1), "base_height")
    builder.ExportInput(plant.get_applied_spatial_force_input_port(), "applied_spatial_force")
    if feedback is None:
        builder.ExportInput(clip.get_input_port(), "action")
        if case_.varied_period:
            builder.Connect(split.get_output_port(1), ff.get_input_port())
    else:
        from ferl_drake.control.latch import ActionLatch
        from ferl_drake.control.policy import NeuralPolicy, PolicyFile

        if isinstance(feedback, PolicyFile):
            if feedback.robot_spec != spec or feedback.case != case_.name:
                raise ValueError(f"the policy was trained on {feedback.robot.get('name')!r} "
                                 f"in case {feedback.case!r}, not {spec.name!r} in "
                                 f"{case_.name!r}")
            # once a control tick, held over finer plant steps (as the env acts)
            feedback = NeuralPolicy(feedback, None if round(ratio) == 1 else control_period)
        builder.AddNamedSystem("feedback", feedback)
        builder.Connect(obs_split.get_output_port(0), feedback.GetInputPort("observation"))
        builder.Connect(feedback.GetOutputPort("action"), clip.get_input_port())
        if case_.varied_period:
            latch = builder.AddNamedSystem("t_step_latch", ActionLatch(1, control_period))
            builder.Connect(split.get_output_port(1), latch.get_input_port())
            builder.Connect(latch.get_output_port(), ff.get_input_port())
    diagram = builder.Build()
    diagram.set_name(f"{spec.name}_{case_.name}")
    initial = np.array([0.0, 0.0, spec.fixed_t_step])
    ending = None
    if spec.terminate_on_contact:
        from ferl_drake.contacts import FootContacts

        ending = FootContacts(plant, spec.terminate_on_contact)
    return RobotDiagram(diagram, plant, scene_graph, ff, spec, case_, layout, plant_options,
                        joint_scale, initial, ending)
