"""A legged robot as data: what FERL needs to know of a model, validated before any simulation.

A ``RobotSpec`` names the model file and its floating base body; the actuated joints in the
order actions, observations and the feedforward use, with their PD gains; the feet (bodies
with contact geometry) in order; the feedforward as a state machine in data — states, each
state's duration (a fixed time, a fraction of the period T, or the policy's period action), and
per state and joint the target law: the paper's cosine lift between θ1 and θ2, a constant, or a
linear blend; the observation's parts in order; the reward and termination (the paper's as
defaults). ``check(spec)`` loads the model into a MultibodyPlant and names the first field
that does not fit it (a joint or foot the model lacks, a feedforward target of an unknown
joint, a duration ≤ 0, an observation part the robot has not), before anything simulates.

``RANGER_MAX`` is the paper's biped expressed this way: the values the code has used all along
(ferl_drake.model's joints and gains, the four-state machine of control.feedforward, the 28
observations of control.observation).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

LAWS = ("cosine_lift", "constant", "linear")  # how a target moves over its state's duration
DURATIONS = ("fixed", "period", "period_fraction")  # a state's length: s, T, or a share of T
OBSERVATION_PARTS = ("base_quaternion", "base_angular_velocity", "base_linear_velocity",
                     "joint_positions", "joint_velocities", "phase")
REWARD_TERMS = ("alive", "upright", "forward_velocity")


class SpecError(ValueError):
    """A robot spec's field does not fit the model or is out of range (the message names it)."""


@dataclasses.dataclass(frozen=True)
class JointTarget:
    """One joint's target over a feedforward state: `law` from `start` to `end` (rad)."""

    joint: str
    law: str = "constant"  # cosine_lift: start + (end − start)(1 − cos 2πt/T)/2; linear: blend
    start: float = 0.0
    end: float = 0.0


@dataclasses.dataclass(frozen=True)
class State:
    name: str
    duration: str = "period"  # fixed (`seconds`), period (T), period_fraction (`fraction`·T)
    seconds: float = 0.0
    fraction: float = 0.0
    targets: tuple[JointTarget, ...] = ()  # joints not named hold their stance angle


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    name: str
    model: str  # a shipped model name (resources.model_file) or a path to an SDF/URDF
    base_body: str
    joints: tuple[str, ...]  # actuated, in action/observation order
    feet: tuple[str, ...]  # bodies with contact geometry, in order
    stance: tuple[float, ...]  # each joint's angle with the foot down (θ1; the start pose)
    states: tuple[State, ...]  # the feedforward's cycle
    kp: float = 1000.0
    kd: float = 50.0
    observation: tuple[str, ...] = OBSERVATION_PARTS
    reward: tuple[str, ...] = REWARD_TERMS  # the paper's 1 − 0.05(|p|+|r|+|y|) + v_x
    upright_weight: float = 0.05
    fall_drop: float = 0.4  # m below the start height ends an episode
    # bodies whose touching the ground also ends one (legged_gym's terminate_after_contacts_on;
    # empty: the paper's fall rule alone)
    terminate_on_contact: tuple[str, ...] = ()
    # rad at |a| = 1 per joint: the FERL feedback (empty: 0.3 each) and rl's offsets (empty:
    # 1.0 each); the fixed period and the varied case's T_step range (s)
    feedback_scale: tuple[float, ...] = ()
    rl_scale: tuple[float, ...] = ()
    fixed_t_step: float = 0.4
    t_step_range: tuple[float, float] = (0.2, 0.6)

    def joint_scale(self, feedforward: bool) -> tuple[float, ...]:
        """The per-joint action scale of a FERL case (True) or of rl (False)."""
        given = self.feedback_scale if feedforward else self.rl_scale
        return tuple(given) or (0.3 if feedforward else 1.0,) * len(self.joints)

    @property
    def observation_size(self) -> int:
        sizes = {"base_quaternion": 4, "base_angular_velocity": 3, "base_linear_velocity": 3,
                 "joint_positions": len(self.joints), "joint_velocities": len(self.joints),
                 "phase": 2}
        return sum(sizes[p] for p in self.observation)


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def check_fields(spec: RobotSpec) -> None:
    """The spec's own consistency (no model needed): SpecError naming the first bad field."""
    if len(set(spec.joints)) != len(spec.joints) or not spec.joints:
        raise SpecError(f"{spec.name}: joints must be distinct names, got {spec.joints}")
    if not spec.feet or len(set(spec.feet)) != len(spec.feet):
        raise SpecError(f"{spec.name}: feet must be distinct body names, got {spec.feet}")
    if len(spec.stance) != len(spec.joints) or not all(_finite(a) for a in spec.stance):
        raise SpecError(f"{spec.name}: stance needs one finite angle per joint "
                        f"({len(spec.joints)}), got {spec.stance}")
    if not (_finite(spec.kp) and spec.kp > 0 and _finite(spec.kd) and spec.kd >= 0):
        raise SpecError(f"{spec.name}: kp must be > 0 and kd >= 0, got {spec.kp}, {spec.kd}")
    if not spec.states:
        raise SpecError(f"{spec.name}: the feedforward needs at least one state")
    for s in spec.states:
        where = f"{spec.name}: state {s.name!r}"
        if s.duration not in DURATIONS:
            raise SpecError(f"{where}: duration must be one of {DURATIONS}, got {s.duration!r}")
        if s.duration == "fixed" and not (_finite(s.seconds) and s.seconds > 0):
            raise SpecError(f"{where}: a fixed duration needs seconds > 0, got {s.seconds}")
        if s.duration == "period_fraction" and not (_finite(s.fraction) and s.fraction >= 0):
            raise SpecError(f"{where}: a period_fraction needs fraction >= 0, got {s.fraction}")
        for t in s.targets:
            if t.joint not in spec.joints:
                raise SpecError(f"{where}: target of an unknown joint {t.joint!r}; the "
                                f"actuated joints are {list(spec.joints)}")
            if t.law not in LAWS:
                raise SpecError(f"{where}: law must be one of {LAWS}, got {t.law!r}")
            if not (_finite(t.start) and _finite(t.end)):
                raise SpecError(f"{where}: joint {t.joint}'s targets must be finite")
    unknown = [p for p in spec.observation if p not in OBSERVATION_PARTS]
    if unknown:
        raise SpecError(f"{spec.name}: unknown observation parts {unknown}; known: "
                        f"{list(OBSERVATION_PARTS)}")
    unknown = [r for r in spec.reward if r not in REWARD_TERMS]
    if unknown:
        raise SpecError(f"{spec.name}: unknown reward terms {unknown}; known: "
                        f"{list(REWARD_TERMS)}")
    if not (_finite(spec.fall_drop) and spec.fall_drop > 0):
        raise SpecError(f"{spec.name}: fall_drop must be > 0 m, got {spec.fall_drop}")
    ends = spec.terminate_on_contact
    if len(set(ends)) != len(ends) or set(ends) & set(spec.feet):
        raise SpecError(f"{spec.name}: terminate_on_contact must be distinct bodies other than "
                        f"the feet (a foot's touchdown would end every episode), got {ends}")
    if not (_finite(spec.upright_weight) and spec.upright_weight >= 0):
        raise SpecError(f"{spec.name}: upright_weight must be >= 0, got {spec.upright_weight}")
    for key in ("feedback_scale", "rl_scale"):
        v = getattr(spec, key)
        if v and (len(v) != len(spec.joints) or not all(_finite(x) and 0 < x <= 10 for x in v)):
            raise SpecError(f"{spec.name}: {key} needs one scale in (0, 10] rad per joint "
                            f"({len(spec.joints)}), got {v}")
    lo_hi = spec.t_step_range
    if not (_finite(spec.fixed_t_step) and 0 < spec.fixed_t_step <= 10 and len(lo_hi) == 2
            and all(_finite(x) for x in lo_hi) and 0 < lo_hi[0] < lo_hi[1] <= 10):
        raise SpecError(f"{spec.name}: fixed_t_step must be in (0, 10] s and t_step_range "
                        f"a (lo < hi) pair in (0, 10] s, got {spec.fixed_t_step}, {lo_hi}")


def check(spec: RobotSpec) -> None:
    """check_fields, then the model itself: it parses, the base body floats, every joint and
    foot exists (feet with collision geometry), and the observation asks only for what the
    robot has (a base's parts need a floating base)."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.framework import DiagramBuilder

    from ferl_drake.resources import model_file

    check_fields(spec)
    path = Path(spec.model)
    if not path.suffix:
        try:
            path = model_file(spec.model)
        except (ValueError, FileNotFoundError) as e:
            raise SpecError(f"{spec.name}: model: {e}") from None
    if not path.is_file():
        raise SpecError(f"{spec.name}: model file not found: {path}")
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.01)
    assert isinstance(plant, MultibodyPlant)
    try:
        Parser(plant).AddModels(str(path))
    except RuntimeError as e:
        raise SpecError(f"{spec.name}: model {path} failed to parse: "
                        f"{str(e).splitlines()[0]}") from None
    plant.Finalize()
    from pydrake.multibody.tree import BodyIndex

    bodies = {plant.get_body(BodyIndex(i)).name() for i in range(plant.num_bodies())}
    if spec.base_body not in bodies:
        raise SpecError(f"{spec.name}: base_body {spec.base_body!r} is not in the model")
    joints = {plant.get_joint(i).name() for i in plant.GetJointIndices()}
    missing = [j for j in spec.joints if j not in joints]
    if missing:
        raise SpecError(f"{spec.name}: joints {missing} are not in the model")
    actuated = {plant.get_joint_actuator(i).joint().name()
                for i in plant.GetJointActuatorIndices()}
    unactuated = [j for j in spec.joints if j not in actuated]
    if unactuated:
        raise SpecError(f"{spec.name}: joints {unactuated} have no actuator in the model")
    # the feet and the bodies whose contact ends an episode: bodies that can touch the ground
    for field, names in (("foot", spec.feet), ("terminate_on_contact:", spec.terminate_on_contact)):
        for name in names:
            if name not in bodies:
                raise SpecError(f"{spec.name}: {field} {name!r} is not a body of the model")
            if not plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name)):
                raise SpecError(f"{spec.name}: {field} {name!r} has no collision geometry, so "
                                f"it never touches the ground")
    floating = plant.GetBodyByName(spec.base_body).is_floating_base_body()
    base_parts = [p for p in spec.observation if p.startswith("base_")]
    if base_parts and not floating:
        raise SpecError(f"{spec.name}: observation parts {base_parts} need a floating base; "
                        f"{spec.base_body!r} is welded or jointed")


def _fields_of(cls, data, where: str) -> dict:
    if not isinstance(data, dict):
        raise SpecError(f"{where} must be a mapping, got {type(data).__name__}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise SpecError(f"{where}: unknown fields {unknown}; known: {names}")
    out = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        v = data[f.name]
        if isinstance(v, list):
            v = tuple(v)
        if f.type.startswith("tuple") and not isinstance(v, tuple):
            raise SpecError(f"{where}.{f.name} must be a list, got {v!r}"[:300])
        if f.type == "tuple[str, ...]" and not all(isinstance(x, str) for x in v):
            raise SpecError(f"{where}.{f.name} must be a list of names, got {v!r}"[:300])
        if f.type.startswith("tuple[float") and not all(_finite(x) for x in v):
            raise SpecError(f"{where}.{f.name} must be a list of finite numbers, got "
                            f"{v!r}"[:300])
        if f.type.startswith("tuple[float"):
            v = tuple(float(x) for x in v)
        if f.type in ("str",) and not isinstance(v, str):
            raise SpecError(f"{where}.{f.name} must be a string, got {v!r}"[:300])
        if f.type == "float" and not _finite(v):
            raise SpecError(f"{where}.{f.name} must be a finite number, got {v!r}"[:300])
        out[f.name] = float(v) if f.type == "float" else v
    return out


def spec_from_dict(data: dict, where: str = "robot spec") -> RobotSpec:
    """A RobotSpec from plain data (a YAML mapping): unknown or mistyped fields are a
    SpecError naming them; check_fields runs on the result."""
    fields = _fields_of(RobotSpec, data, where)
    states = []
    for i, s in enumerate(fields.get("states", ())):
        sf = _fields_of(State, s, f"{where}.states[{i}]")
        sf["targets"] = tuple(JointTarget(**_fields_of(JointTarget, t, f"{where}.states[{i}]"
                                                                         f".targets[{j}]"))
                              for j, t in enumerate(sf.get("targets", ())))
        states.append(State(**sf))
    fields["states"] = tuple(states)
    missing = [f.name for f in dataclasses.fields(RobotSpec)
               if f.default is dataclasses.MISSING and f.name not in fields]
    if missing:
        raise SpecError(f"{where}: missing fields {missing}")
    spec = RobotSpec(**fields)
    check_fields(spec)
    return spec


def spec_to_dict(spec: RobotSpec) -> dict:
    """Plain data (lists, not tuples) that spec_from_dict reads back to an equal spec."""
    def plain(v):
        if isinstance(v, (tuple, list)):
            return [plain(x) for x in v]
        if dataclasses.is_dataclass(v):
            return {k: plain(x) for k, x in dataclasses.asdict(v).items()}
        return v
    return {f.name: plain(getattr(spec, f.name)) for f in dataclasses.fields(spec)}


MAX_EXTENDS = 8  # a spec's chain of `extends` (a variant of a variant …) is at most this long


def load_spec(path: str | Path, _chain: tuple[Path, ...] = ()) -> RobotSpec:
    """A robot spec from a YAML file (the strict loader of the training config); a relative
    ``model`` path is taken from the spec file's folder.

    ``extends: BASE`` (a shipped spec's name, or a spec file's path from this file's folder)
    makes the file a variant: the base spec's fields, with the ones this file gives replacing
    them whole (e.g. ``extends: quadruped``, a new ``name`` and ``terminate_on_contact:
    [torso]``), so a variant does not copy its robot."""
    from ferl_drake.training.config import ConfigError, parse_yaml

    path = Path(path)
    if not path.is_file():
        raise SpecError(f"robot spec not found: {path}")
    if path.stat().st_size > 1_000_000:
        raise SpecError(f"robot spec {path} is over 1,000,000 bytes")
    where = f"robot spec {path}"
    try:
        data = parse_yaml(path.read_text(errors="replace"), where)
    except ConfigError as e:
        raise SpecError(str(e)) from None
    if isinstance(data, dict) and "extends" in data:
        data = dict(data)
        base = data.pop("extends")
        if not (isinstance(base, str) and base):
            raise SpecError(f"{where}: extends must be a shipped spec's name or a spec file's "
                            f"path, got {base!r}"[:300])
        chain = _chain + (path.resolve(),)
        if Path(base).suffix:
            base_path = path.parent / base
        else:
            from ferl_drake.resources import robot_spec_path

            base_path = robot_spec_path(base)
        if base_path.resolve() in chain:
            raise SpecError(f"{where}: extends {base!r} goes round in a circle")
        if len(chain) >= MAX_EXTENDS:
            raise SpecError(f"{where}: more than {MAX_EXTENDS} specs extend one another")
        inherited = spec_to_dict(load_spec(base_path, chain))
        if Path(inherited["model"]).suffix:  # the base's file, found from the base's folder
            inherited["model"] = str(Path(inherited["model"]).resolve())
        data = {**inherited, **data}
    spec = spec_from_dict(data, where)
    model = Path(spec.model)
    if model.suffix and not model.is_absolute():
        spec = dataclasses.replace(spec, model=str(path.parent / model))
    return spec


def ranger_max_spec(feedforward=None, action_scale=None, model: str | None = None,
                    plant=None) -> RobotSpec:
    """Ranger Max as a spec: the paper's four-state machine with `feedforward`
    (FeedforwardParams; default its defaults), the periods and per-case joint scales of
    `action_scale` (an ActionScale; default the cases' own), the versioned `model` (default the
    current one) and the PD gains of `plant` (PlantOptions). A policy's trained setting maps
    onto it: ``ranger_max_spec(s.feedforward, s.action_scale, s.model, s.plant)``."""
    from ferl_drake.control.feedforward import FeedforwardParams
    from ferl_drake.diagram import CASES, ActionScale
    from ferl_drake.model import BASE_BODY, FOOT_BODIES, JOINT_NAMES, PlantOptions
    from ferl_drake.resources import CURRENT_MODEL

    ff = feedforward or FeedforwardParams()
    plant = plant or PlantOptions()
    stance = []
    for side in ("left", "right"):
        stance += [0.0, *ff.theta_down]

    def lift(side):
        return tuple(JointTarget(f"{side}_{j}", "cosine_lift", a, b) for j, a, b in zip(
            ("hip_pitch", "knee", "ankle"), ff.theta_down, ff.theta_up))

    ds = ff.double_stance_fraction
    states = (State("left_lift", "period", targets=lift("left")),
              State("double_stance_1", "period_fraction", fraction=ds),
              State("right_lift", "period", targets=lift("right")),
              State("double_stance_2", "period_fraction", fraction=ds))
    scale = action_scale or ActionScale()
    if scale.t_step_ramp > 0:  # a spec's period is the policy's from the first tick
        raise ValueError(f"a T_step ramp (action_scale.t_step_ramp {scale.t_step_ramp} s) has "
                         f"no robot-spec form; run this policy with ferl_drake/RangerMax-v0")
    ferl = tuple(action_scale.joint if action_scale else CASES["ferl_fixed"].default_joint_scale)
    rl = tuple(action_scale.joint if action_scale else CASES["rl"].default_joint_scale)
    return RobotSpec(name="ranger_max", model=model or CURRENT_MODEL, base_body=BASE_BODY,
                     joints=JOINT_NAMES, feet=FOOT_BODIES, stance=tuple(stance), states=states,
                     kp=plant.kp, kd=plant.kd, fixed_t_step=scale.fixed_t_step,
                     t_step_range=scale.t_step_range, feedback_scale=ferl * 2, rl_scale=rl * 2)


RANGER_MAX = ranger_max_spec()


def feedforward_system(spec: RobotSpec, period: float, t_step: float | None,
                       enabled: bool = True, min_t_step: float = 0.05):
    """The spec's feedforward state machine as one C++ Drake system (a SymbolicVectorSystem,
    no Python in the step loop): state (k, t_p, T held), input T_step when `t_step` is None
    (the policy's period action), output the joints' targets and (k, t_p).

    A state ends at the first tick where t_p + period ≥ its duration (the same rule and
    tolerance as control.feedforward). A "cosine_lift" target moves start → end → start over
    the held T (the paper's Eq. 1), "linear" from start to end over the state's duration,
    "constant" holds start; joints a state does not name hold their stance angle. With
    `enabled` False every target is 0 (the rl case still observes the phase).
    """
    from pydrake.symbolic import Expression, Variable, cos, if_then_else
    from pydrake.symbolic import max as sym_max
    from pydrake.systems.primitives import SymbolicVectorSystem

    from ferl_drake.control.feedforward import _TOL

    check_fields(spec)
    k, t, t_held = Variable("k_p"), Variable("t_p"), Variable("t_step_held")
    inputs = []
    if t_step is None:
        u = Variable("t_step")
        inputs = [u]
        t_in = sym_max(u, min_t_step)
    else:
        t_in = Expression(t_step)
    n = len(spec.states)

    def length(s: State, T):
        if s.duration == "fixed":
            return Expression(s.seconds)
        return T if s.duration == "period" else s.fraction * T

    def by_state(values):
        """values[i] where k == i (a chain of if_then_else; the last is the default)."""
        out = values[-1]
        for i in range(n - 2, -1, -1):
            out = if_then_else(abs(k - i) < 0.5, values[i], out)
        return out

    duration = by_state([length(s, t_in) for s in spec.states])
    t_next = t + period
    switch = t_next >= duration - _TOL
    dynamics = [if_then_else(switch, if_then_else(k > n - 1.5, Expression(0.0), k + 1.0), k),
                if_then_else(switch, Expression(0.0), t_next), t_in]
    s_cos = 0.5 * (1.0 - cos(2.0 * math.pi * t / sym_max(t_held, min_t_step)))
    angles = []
    for j, joint in enumerate(spec.joints):
        if not enabled:
            angles.append(Expression(0.0))
            continue
        per_state = []
        for s in spec.states:
            target = next((x for x in s.targets if x.joint == joint), None)
            if target is None:
                per_state.append(Expression(spec.stance[j]))
            elif target.law == "cosine_lift":
                per_state.append(target.start + (target.end - target.start) * s_cos)
            elif target.law == "linear":
                held = length(s, sym_max(t_held, min_t_step))
                per_state.append(target.start + (target.end - target.start) * t / held)
            else:
                per_state.append(Expression(target.start))
        angles.append(by_state(per_state))
    return SymbolicVectorSystem(state=[k, t, t_held], input=inputs, dynamics=dynamics,
                                output=angles + [k, t], time_period=period)
