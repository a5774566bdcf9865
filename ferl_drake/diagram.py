"""One function that builds the FERL diagram: plant, feedforward + feedback, Adder, built-in PD."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import (
    Adder,
    AffineSystem,
    ConstantVectorSource,
    Demultiplexer,
    MatrixGain,
    Multiplexer,
    Saturation,
    SymbolicVectorSystem,
)

from ferl_drake.control.feedforward import (
    CONTROL_PERIOD,
    FIXED_T_STEP,
    FeedforwardParams,
    FeedforwardStateMachine,
    crouch_angles,
)
from ferl_drake.control.latch import ActionLatch
from ferl_drake.control.observation import OBS_DIM, observation_map
from ferl_drake.model import (
    MODEL_PATH,
    PlantOptions,
    StateLayout,
    add_ranger_max,
    standing_positions,
)
from ferl_drake.simulation import FerlSimulator

if typing.TYPE_CHECKING:  # the policy's module loads torch: imported where a policy is used
    from ferl_drake.control.policy import PolicyFile


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    feedforward: bool  # feedforward angles added to the feedback
    varied_period: bool  # T_step is the policy's 9th action
    # rad at |a| = 1 for hip roll, hip pitch, knee, ankle: the offsets alone need the full
    # range (rl); a FERL feedback of ±1 rad can cancel the feedforward's swing, ±0.3 rad
    # corrects it (docs/results.md, "what was tried"). The one home of the per-case default.
    default_joint_scale: tuple[float, float, float, float] = (0.3, 1.0, 1.0, 0.6)

    @property
    def action_dim(self) -> int:
        return 9 if self.varied_period else 8


CASES = {
    "rl": Case("rl", feedforward=False, varied_period=False),
    "ferl_fixed": Case("ferl_fixed", feedforward=True, varied_period=False,
                       default_joint_scale=(0.3, 0.3, 0.3, 0.3)),
    "ferl_varied": Case("ferl_varied", feedforward=True, varied_period=True,
                        default_joint_scale=(0.3, 0.3, 0.3, 0.3)),
}


def get_case(name: str) -> Case:
    try:
        return CASES[name]
    except KeyError:
        raise ValueError(f"unknown case {name!r}; choose one of {sorted(CASES)}") from None


@dataclasses.dataclass(frozen=True)
class ActionScale:
    """Maps an action a ∈ [−1, 1] to joint-target offsets and T_step (docs/env.md#actions).

    Each case has its own default (``ActionScale.for_case``); the bare constructor's joint
    scale is rl's."""

    # rad at |a| = 1 for hip roll, hip pitch, knee, ankle
    joint: tuple[float, float, float, float] = (0.3, 1.0, 1.0, 0.6)
    fixed_t_step: float = FIXED_T_STEP  # s, the paper's fixed period
    t_step_range: tuple[float, float] = (0.2, 0.6)  # s, varied case
    # s; varied case: over an episode's first t_step_ramp seconds the commanded T_step is
    # blended linearly from fixed_t_step (the standing rhythm) to the policy's, because most
    # falls begin while accelerating from rest (docs/falls.md). 0: off, the paper's.
    t_step_ramp: float = 0.0

    @classmethod
    def from_dict(cls, data: dict | None) -> "ActionScale":
        """From a saved mapping (a policy file's ``action_scale``); empty or None: the default."""
        if data is not None and not isinstance(data, dict):
            names = sorted(f.name for f in dataclasses.fields(cls))
            raise ValueError(f"an action scale is a mapping of {names}, got "
                             f"{type(data).__name__}")
        data = dict(data or {})
        names = {f.name for f in dataclasses.fields(cls)}
        if set(data) - names:
            raise ValueError(f"unknown action scale keys {sorted(set(data) - names)}; "
                             f"known: {sorted(names)}")
        def number(v):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise ValueError(f"action scale values must be numbers, got {v!r}")
            return float(v)

        for key in ("joint", "t_step_range"):
            if key in data:
                if not isinstance(data[key], (list, tuple)):
                    raise ValueError(f"action scale {key} must be a list, got {data[key]!r}")
                data[key] = tuple(number(v) for v in data[key])
        for key in ("fixed_t_step", "t_step_ramp"):
            if key in data:
                data[key] = number(data[key])
        scale = cls(**data)
        if len(scale.joint) != 4 or len(scale.t_step_range) != 2 or not all(
                np.isfinite(v) and 0 < v <= 10 for v in (*scale.joint, scale.fixed_t_step,
                                                          *scale.t_step_range)) \
                or not scale.t_step_range[0] < scale.t_step_range[1]:
            raise ValueError(f"action scale needs 4 joint scales, a fixed_t_step and a (lo < "
                             f"hi) t_step_range, each in (0, 10], got {scale}")
        if not (np.isfinite(scale.t_step_ramp) and 0 <= scale.t_step_ramp <= 60):
            raise ValueError(f"action scale t_step_ramp must be in [0, 60] s, got "
                             f"{scale.t_step_ramp}")
        return scale

    @classmethod
    def for_case(cls, case: str | Case) -> "ActionScale":
        """The scale a case trains with unless told otherwise (Case.default_joint_scale)."""
        case = get_case(case) if isinstance(case, str) else case
        return cls(joint=case.default_joint_scale)

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(self).items()}

    def matrix(self, case: Case) -> tuple[np.ndarray, np.ndarray]:
        """(D, y0) with [8 offsets, T_step] = D a + y0."""
        D = np.zeros((9, case.action_dim))
        D[:8, :8] = np.diag(np.tile(self.joint, 2))
        y0 = np.zeros(9)
        if case.varied_period:
            lo, hi = self.t_step_range
            D[8, 8] = (hi - lo) / 2
            y0[8] = (hi + lo) / 2
        else:
            y0[8] = self.fixed_t_step
        return D, y0


@dataclasses.dataclass
class FerlDiagram:
    diagram: Diagram
    plant: object
    scene_graph: object
    feedforward: FeedforwardStateMachine
    feedback: LeafSystem | None  # None: the action is the diagram's exported input port
    layout: StateLayout
    case: Case
    plant_options: PlantOptions
    action_scale: ActionScale

    @property
    def autonomous_after(self) -> float:
        """Seconds into a run after which the closed loop no longer depends on time: the
        T_step ramp's duration where the varied case has one (the ramp reads the diagram's
        clock), else 0. A return map's strides start there (gait.limit_cycle.FerlReturnMap)."""
        return t_step_ramp(self.case, self.action_scale)

    def start_positions(self) -> np.ndarray:
        """The θ1 crouch of the feedforward, soles on the ground (or hung, when welded)."""
        return standing_positions(self.plant, self.scene_graph,
                                  crouch_angles(self.feedforward.params))

    def create_context(self):
        """A default context with the robot in the start crouch: ready to simulate."""
        context = self.diagram.CreateDefaultContext()
        self.plant.SetPositions(self.plant.GetMyMutableContextFromRoot(context),
                                self.start_positions())
        return context

    def simulator(self, context=None) -> FerlSimulator:
        """The diagram's simulator: Drake's, with the base quaternion renormalized after every
        plant step unless ``plant_options.unit_quaternion`` is False. Every rollout in this
        package steps through it."""
        return FerlSimulator(self.diagram, context, plant=self.plant,
                             renormalize=self.plant_options.unit_quaternion)

    def action_input_port(self):
        return self.diagram.GetInputPort("action")

    def observation_with_height_port(self):
        """The subsystem port giving [observation (28); base height] in one evaluation."""
        return self.diagram.GetSubsystemByName("observation").get_output_port()


def build_diagram(
    case: str | None = None,
    *,
    feedback: LeafSystem | PolicyFile | str | Path | None = None,
    setting=None,
    plant_options: PlantOptions | None = None,
    feedforward: FeedforwardParams | None = None,
    action_scale: ActionScale | None = None,
    model_path: str | Path | None = None,
    hang_height: float | None = None,
    control_period: float = CONTROL_PERIOD,
    meshcat=None,
) -> FerlDiagram:
    """Ranger Max under FERL control (Fig. 1 of the paper)::

        feedback ──action──> scale ──offsets──> Adder ──> [q_d; 0] ──> plant (built-in PD)
                                   └─T_step─> feedforward ──angles──┘

    `feedback` is None (the diagram exports an ``action`` input port: the Gymnasium env),
    a policy file / PolicyFile (a NeuralPolicy system), or any system with an ``action``
    output (or a single output) and optional inputs ``observation`` (the paper's 28),
    ``plant_state`` and ``phase``, connected when present (a user's own controller).
    The diagram always exports the ``observation`` (28) and ``base_height`` (1) outputs and the
    plant's ``applied_spatial_force`` input (pushes; left without a value it applies nothing).
    `action_scale` maps actions to joint offsets and T_step; None: the one a policy file was
    trained with, else the case's (``ActionScale.for_case``).
    `model_path`: the robot's SDF and `feedforward` the stepping parameters; None: those a
    policy file was trained with, else models/ranger_max.sdf and the default FeedforwardParams.
    `plant_options`: the physics; None: those a policy file was trained in, else PlantOptions().
    `hang_height` welds the torso at that height (the paper's robot hung in the air).
    The feedforward ticks every `control_period` (the paper's 0.01 s); a policy file's
    NeuralPolicy acts at each control tick and holds its action over finer plant steps, as the
    env does (a user's own feedback system acts whenever the plant reads it).
    `setting` (a ferl_drake.setting.Setting; default: a policy file's trained setting) gives
    every one of these at once; an argument given beside it replaces its field (explicitly).
    `case`: None is the setting's or policy's case, else ferl_fixed.
    """
    from ferl_drake.control.policy import PolicyFile

    if isinstance(feedback, (str, Path)):
        feedback = PolicyFile.load(feedback)
    if setting is None and isinstance(feedback, PolicyFile):
        setting = feedback.trained_setting
    if setting is not None:
        from ferl_drake.resources import model_file

        case = case or setting.case
        feedforward = feedforward or setting.feedforward
        plant_options = plant_options or setting.plant
        model_path = model_path or model_file(setting.model)
        if action_scale is None and not isinstance(feedback, PolicyFile):
            action_scale = setting.action_scale
        if control_period == CONTROL_PERIOD:
            control_period = setting.control_period
    case_ = get_case(case or "ferl_fixed")
    model_path, feedforward, plant_options = trained_setting(
        feedback if isinstance(feedback, PolicyFile) else None, model_path, feedforward,
        plant_options)
    ratio = control_period / plant_options.time_step
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(f"control_period {control_period} must be a whole multiple of the "
                         f"plant step {plant_options.time_step}")
    # A policy acts once a control tick, in a plant that may step finer (env.plant_step).
    feedback = _feedback_system(feedback, case_, None if round(ratio) == 1 else control_period)
    action_scale = _resolve_action_scale(action_scale, feedback, case_)
    builder = DiagramBuilder()
    plant, scene_graph = add_ranger_max(builder, plant_options, model_path, hang_height)
    plant.set_name("plant")
    layout = StateLayout.of(plant)
    ff = FeedforwardStateMachine(
        feedforward, period=control_period, enabled=case_.feedforward,
        t_step=None if case_.varied_period else action_scale.fixed_t_step)
    builder.AddSystem(ff.system)
    clip, t_step = _add_action_path(builder, plant, layout, ff, case_, action_scale)
    observation = _add_observation(builder, plant, layout, ff, hang_height)
    # Pushes and other disturbances (ExternallyAppliedSpatialForce list); no value = no force.
    builder.ExportInput(plant.get_applied_spatial_force_input_port(), "applied_spatial_force")
    if feedback is None:
        builder.ExportInput(clip.get_input_port(), "action")
    else:
        _connect_feedback(builder, feedback, plant, ff, observation, clip, case_)
        if case_.varied_period:  # the period the plant stepped with (ActionLatch explains)
            latch = builder.AddNamedSystem("t_step_latch", ActionLatch(1, control_period))
            builder.Connect(t_step, latch.get_input_port())
            t_step = latch.get_output_port()
    if case_.varied_period:
        builder.Connect(t_step, ff.GetInputPort("t_step"))
    if meshcat is not None:
        from pydrake.visualization import AddDefaultVisualization

        from ferl_drake.gait.render import add_ground_marks

        add_ground_marks(scene_graph, perception=False)  # illustration only: no physics
        AddDefaultVisualization(builder, meshcat)
    diagram = builder.Build()
    diagram.set_name(f"ranger_max_{case_.name}")
    return FerlDiagram(diagram, plant, scene_graph, ff, feedback, layout, case_, plant_options,
                       action_scale)


def trained_setting(policy: PolicyFile | None, model_path, feedforward, plant_options=None):
    """(model_path, feedforward, plant_options): those given, else the ones the policy was
    trained with, else models/ranger_max.sdf, the default FeedforwardParams and PlantOptions."""
    trained = policy.trained_setting if policy is not None else None
    if plant_options is None:
        plant_options = trained.plant if trained is not None else PlantOptions()
    if model_path is None:
        from ferl_drake.resources import model_file

        model_path = model_file(trained.model) if trained is not None else MODEL_PATH
    if feedforward is None:
        feedforward = trained.feedforward if trained is not None else FeedforwardParams()
    return model_path, feedforward, plant_options


def _feedback_system(feedback, case: Case, period: float | None = None):
    """A PolicyFile as a NeuralPolicy system (holding its action for ``period``; None: every
    plant step), checked against the case."""
    from ferl_drake.control.policy import NeuralPolicy, PolicyFile

    if isinstance(feedback, PolicyFile):
        if feedback.case and feedback.case != case.name:
            raise ValueError(f"the policy was trained for case {feedback.case!r}, not "
                             f"{case.name!r}; build the diagram with case="
                             f"{feedback.case!r}")
        if feedback.act_dim != case.action_dim:
            raise ValueError(
                f"policy outputs {feedback.act_dim} actions but case {case.name!r} takes "
                f"{case.action_dim}")
        feedback = NeuralPolicy(feedback, period)
    return feedback


def _add_action_path(builder, plant, layout, ff, case: Case, action_scale: ActionScale):
    """clip → scale → (offsets + feedforward angles) → desired state of the built-in PD.
    Returns the clip system (its input takes the action) and the T_step output port."""
    D, y0 = action_scale.matrix(case)
    scale = builder.AddNamedSystem(
        "action_scale",
        AffineSystem(A=np.zeros((0, 0)), B=np.zeros((0, case.action_dim)), f0=np.zeros(0),
                     C=np.zeros((9, 0)), D=D, y0=y0),
    )
    clip = builder.AddNamedSystem("action_clip", Saturation(
        -np.ones(case.action_dim), np.ones(case.action_dim)))
    builder.Connect(clip.get_output_port(), scale.get_input_port())
    split = builder.AddNamedSystem("split", Demultiplexer([8, 1]))  # offsets, T_step
    t_step = split.get_output_port(1)
    if t_step_ramp(case, action_scale) > 0:
        t_step = _add_t_step_ramp(builder, t_step, action_scale)
    adder = builder.AddNamedSystem("adder", Adder(2, 8))
    # Canonical joint order -> the plant's actuator order, desired velocities zero.
    to_state = np.zeros((16, 8))
    to_state[np.arange(8), layout.actuated_joints] = 1.0
    desired = builder.AddNamedSystem("desired_state", MatrixGain(to_state))
    builder.Connect(scale.get_output_port(), split.get_input_port())
    builder.Connect(ff.GetOutputPort("joint_angles"), adder.get_input_port(0))
    builder.Connect(split.get_output_port(0), adder.get_input_port(1))
    builder.Connect(adder.get_output_port(), desired.get_input_port())
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(
        plant.GetModelInstanceByName("ranger_max")))
    return clip, t_step


def t_step_ramp(case: Case, action_scale: ActionScale) -> float:
    """The T_step ramp's duration in s (0: none); only the varied case's period ramps."""
    return float(action_scale.t_step_ramp) if case.varied_period else 0.0


def _add_t_step_ramp(builder, t_step, action_scale: ActionScale):
    """T = T_fixed + min(t / ramp, 1) (T_policy − T_fixed), t the context time (0 at an
    episode's start), evaluated in C++ like the feedforward."""
    from pydrake.symbolic import Variable
    from pydrake.symbolic import min as sym_min

    t, u = Variable("t"), Variable("t_step_policy")
    fixed = action_scale.fixed_t_step
    ramp = builder.AddNamedSystem("t_step_ramp", SymbolicVectorSystem(
        time=t, input=[u], output=[fixed + sym_min(t / action_scale.t_step_ramp, 1.0)
                                   * (u - fixed)]))
    builder.Connect(t_step, ramp.get_input_port())
    return ramp.get_output_port()


def _add_observation(builder, plant, layout, ff, hang_height):
    """The observation (paper Sec. 2.3) and base height as one C++ system (one Eval per env
    step), exported as ``observation`` and ``base_height``; returns the observation port."""
    obs_in = builder.AddNamedSystem("observation_input", Multiplexer(
        [layout.nq + layout.nv, 2]))
    D_obs, y0_obs = observation_map(layout)
    D_z = np.zeros((1, D_obs.shape[1]))
    if layout.floating:
        D_z[0, 6] = 1.0  # q = [quaternion 4, position 3, joints]
    y0_z = [0.0 if layout.floating else hang_height]
    obs = builder.AddNamedSystem("observation", AffineSystem(
        A=np.zeros((0, 0)), B=np.zeros((0, D_obs.shape[1])), f0=np.zeros(0),
        C=np.zeros((OBS_DIM + 1, 0)), D=np.vstack([D_obs, D_z]), y0=np.r_[y0_obs, y0_z]))
    obs_split = builder.AddNamedSystem("observation_split", Demultiplexer([OBS_DIM, 1]))
    builder.Connect(plant.get_state_output_port(), obs_in.get_input_port(0))
    builder.Connect(ff.GetOutputPort("phase"), obs_in.get_input_port(1))
    builder.Connect(obs_in.get_output_port(), obs.get_input_port())
    builder.Connect(obs.get_output_port(), obs_split.get_input_port())
    builder.ExportOutput(obs_split.get_output_port(0), "observation")
    builder.ExportOutput(obs_split.get_output_port(1), "base_height")
    return obs_split.get_output_port(0)


def _connect_feedback(builder, feedback, plant, ff, observation, clip, case: Case) -> None:
    """A feedback system's optional inputs (observation, plant_state, phase) and its action."""
    builder.AddSystem(feedback)
    if not feedback.get_name() or feedback.get_name().startswith("drake/"):
        feedback.set_name("feedback")
    if feedback.HasInputPort("observation"):
        builder.Connect(observation, feedback.GetInputPort("observation"))
    if feedback.HasInputPort("plant_state"):
        builder.Connect(plant.get_state_output_port(), feedback.GetInputPort("plant_state"))
    if feedback.HasInputPort("phase"):
        builder.Connect(ff.GetOutputPort("phase"), feedback.GetInputPort("phase"))
    out = (feedback.GetOutputPort("action") if feedback.HasOutputPort("action")
           else feedback.get_output_port())
    if out.size() != case.action_dim:
        raise ValueError(f"feedback output has size {out.size()}, case {case.name!r} "
                         f"takes {case.action_dim} actions")
    builder.Connect(out, clip.get_input_port())


def _resolve_action_scale(given: ActionScale | None, feedback, case: Case) -> ActionScale:
    # A policy only works with the scale it was trained with; its file says which.
    from ferl_drake.control.policy import NeuralPolicy

    saved = feedback.policy.action_scale if isinstance(feedback, NeuralPolicy) else None
    if not saved:
        return given or ActionScale.for_case(case)
    trained = ActionScale.from_dict(saved)
    if given is not None and given != trained:
        raise ValueError(f"action_scale {given} differs from the {trained} the policy was "
                         "trained with")
    return trained


def hold_still_feedback(case: str = "ferl_fixed") -> LeafSystem:
    """A feedback source that outputs the zero action (feedforward alone; T_step mid-range)."""
    return ConstantVectorSource(np.zeros(get_case(case).action_dim))
