"""The Ranger Max model: the SDF in a MultibodyPlant, joint order, PD gains, start pose."""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, HalfSpace, ProximityProperties, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import PdControllerGains

from ferl_drake.control.feedforward import CONTROL_PERIOD
from ferl_drake.resources import CURRENT_MODEL, model_file

MODEL_PATH = model_file(CURRENT_MODEL)  # the current version (resources.CURRENT_MODEL)

SIDES = ("left", "right")
JOINTS_PER_LEG = ("hip_roll", "hip_pitch", "knee", "ankle")
#: Canonical joint order used by actions, observations and the feedforward.
JOINT_NAMES = tuple(f"{s}_{j}" for s in SIDES for j in JOINTS_PER_LEG)
FOOT_BODIES = ("left_foot", "right_foot")
BASE_BODY = "torso"


class ModelError(ValueError):
    """The robot model file is missing or does not describe Ranger Max."""


@dataclasses.dataclass(frozen=True)
class PlantOptions:
    """Physics settings of the plant (docs/model.md#simulation-settings justifies the defaults)."""

    time_step: float = CONTROL_PERIOD  # s: the plant steps once per control step
    discrete_contact_approximation: str = "lagged"
    kp: float = 1000.0  # Nm/rad, built-in PD of every actuator
    kd: float = 50.0  # Nm s/rad
    # The ground's own Coulomb μ. Drake combines it with each sole's μ (1.0 in the SDF) as
    # 2·μg·μs/(μg + μs), so this is NOT the friction a foot feels unless both are equal; set
    # effective_friction for that.
    ground_friction: float = 1.0
    # The foot–ground μ itself (the ground's μ is then solved for); None: use ground_friction.
    effective_friction: float | None = None
    # Renormalize the floating base's quaternion after every plant step (FerlSimulator; Drake
    # leaves it drifting, drake issue 14800). False: the drifting physics that every policy
    # shipped before the mend was trained in (docs/evaluation.md#the-unit-quaternion).
    unit_quaternion: bool = True

    def __post_init__(self):
        if not isinstance(self.unit_quaternion, bool):
            raise ValueError(f"PlantOptions.unit_quaternion must be True or False, got "
                             f"{self.unit_quaternion!r}")
        for name in ("time_step", "kp", "kd", "ground_friction"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"PlantOptions.{name} must be a finite number, got {v!r}")
        if self.effective_friction is not None and not (
                isinstance(self.effective_friction, (int, float))
                and math.isfinite(self.effective_friction)):
            raise ValueError(f"PlantOptions.effective_friction must be a finite number or "
                             f"None, got {self.effective_friction!r}")
        if not (0 < self.time_step <= 0.1):
            raise ValueError(f"PlantOptions.time_step must be in (0, 0.1] s, got "
                             f"{self.time_step}")
        if self.discrete_contact_approximation not in ("sap", "lagged", "similar"):
            # The built-in PD controllers are silently ignored under TAMSI.
            raise ValueError(
                "PlantOptions.discrete_contact_approximation must be one of sap/lagged/similar "
                f"(the built-in PD needs a SAP-family solver), got "
                f"{self.discrete_contact_approximation!r}"
            )
        if not (self.kp > 0 and self.kd >= 0):
            raise ValueError(f"PD gains must be kp > 0, kd >= 0, got kp={self.kp}, kd={self.kd}")
        if not (self.ground_friction > 0):
            raise ValueError(f"PlantOptions.ground_friction must be > 0, got "
                             f"{self.ground_friction}")
        if self.effective_friction is not None and not self.effective_friction > 0:
            raise ValueError(f"PlantOptions.effective_friction must be > 0, got "
                             f"{self.effective_friction}")


def combined_friction(mu_a: float, mu_b: float) -> float:
    """Drake's rule for two touching geometries' Coulomb μ (CoulombFriction combination)."""
    return 2 * mu_a * mu_b / (mu_a + mu_b)


def ground_friction_for(effective: float, sole: float) -> float:
    """The ground μ that, combined with a sole's μ, gives ``effective`` (< 2·sole)."""
    if not 0 < effective < 2 * sole:
        raise ValueError(f"an effective friction of {effective} needs a ground μ beyond any "
                         f"value: with the soles' μ = {sole} it must be below {2 * sole}")
    return effective * sole / (2 * sole - effective)


def check_model_file(path: Path) -> None:
    """Raises ModelError naming the problem if `path` is not a readable Ranger Max SDF."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"robot model not found: {path}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ModelError(f"robot model {path} is not well-formed XML: {e}") from None
    joints = {j.get("name"): j for j in root.iter("joint")}
    missing = [n for n in JOINT_NAMES if n not in joints]
    if missing:
        raise ModelError(f"robot model {path} lacks the joints {missing}")
    for name in JOINT_NAMES:
        if joints[name].get("type") != "revolute":
            raise ModelError(f"robot model {path}: joint {name} must be revolute")
        effort = joints[name].find("axis/limit/effort")
        if effort is None or float(effort.text) <= 0:
            raise ModelError(f"robot model {path}: joint {name} needs a positive effort limit")


def add_ranger_max(
    builder,
    options: PlantOptions = PlantOptions(),
    model_path: Path | str = MODEL_PATH,
    weld_base_height: float | None = None,
):
    """Adds plant + scene graph with Ranger Max on flat ground; returns (plant, scene_graph).

    The plant is finalized, each actuator has the built-in (implicit) PD controller with the
    options' gains, so the plant's desired-state input drives the joints. With
    `weld_base_height` the torso is welded upright at that height: the robot hangs in the air.
    """
    model_path = Path(model_path)
    check_model_file(model_path)
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=options.time_step,
            discrete_contact_approximation=options.discrete_contact_approximation,
            contact_model="point",  # sphere-vs-halfspace only: no hydroelastic meshes needed
        ),
        builder,
    )
    parser = Parser(plant)
    parser.SetStrictParsing()  # Drake's warnings (e.g. an invalid inertia) are errors here
    try:
        (instance,) = parser.AddModels(str(model_path))
    except RuntimeError as e:
        raise ModelError(f"robot model {model_path} failed to parse: {e}") from None
    ground = ProximityProperties()
    mu = options.ground_friction
    if options.effective_friction is not None:
        mu = ground_friction_for(options.effective_friction, sole_friction(plant, scene_graph))
    AddContactMaterial(friction=CoulombFriction(mu, mu), properties=ground)
    plant.RegisterCollisionGeometry(
        plant.world_body(), RigidTransform(), HalfSpace(), "ground", ground
    )
    # A thin box rather than the half space: Meshcat does not draw half spaces. It covers
    # x from −30 to 630 m, beyond any rollout's reach (render.add_ground_marks stripes it).
    plant.RegisterVisualGeometry(
        plant.world_body(), RigidTransform([300.0, 0.0, -0.05]), Box(660.0, 60.0, 0.1),
        "ground_visual", np.array([0.85, 0.85, 0.8, 1.0])
    )
    if weld_base_height is not None:
        plant.WeldFrames(
            plant.world_frame(),
            plant.GetFrameByName(BASE_BODY, instance),
            RigidTransform([0.0, 0.0, weld_base_height]),
        )
    for name in JOINT_NAMES:
        actuator = plant.GetJointActuatorByName(name, instance)
        actuator.set_controller_gains(PdControllerGains(p=options.kp, d=options.kd))
    check_physics(plant, instance, model_path)
    plant.Finalize()
    return plant, scene_graph


def sole_friction(plant: MultibodyPlant, scene_graph) -> float:
    """The static μ of the feet's collision geometries (one value: the SDF gives all soles
    the same)."""
    inspector = scene_graph.model_inspector()
    values = set()
    for foot in FOOT_BODIES:
        for gid in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(foot)):
            props = inspector.GetProximityProperties(gid)
            if props is not None and props.HasProperty("material", "coulomb_friction"):
                values.add(props.GetProperty("material", "coulomb_friction").static_friction())
    if len(values) != 1:
        raise ModelError(f"the soles must share one friction coefficient, found {values}")
    return values.pop()


def check_physics(plant: MultibodyPlant, instance, model_path) -> None:
    """A model that parses but cannot be simulated is a ModelError, before the plant is used:
    masses must be positive and finite, inertias physically valid (positive, triangle
    inequality), joint limits ordered, effort and velocity limits positive."""
    context = plant.CreateDefaultContext() if plant.is_finalized() else None
    for index in plant.GetBodyIndices(instance):
        body = plant.get_body(index)
        M = body.default_spatial_inertia() if context is None else \
            body.CalcSpatialInertiaInBodyFrame(context)
        mass = M.get_mass()
        if not (np.isfinite(mass) and mass > 0):
            raise ModelError(f"robot model {model_path}: body {body.name()!r} has mass {mass}; "
                             f"masses must be positive")
        if not M.IsPhysicallyValid():
            raise ModelError(f"robot model {model_path}: body {body.name()!r} has a physically "
                             f"invalid inertia (moments must be positive and satisfy the "
                             f"triangle inequality)")
    for name in JOINT_NAMES:
        joint = plant.GetJointByName(name, instance)
        lo, hi = joint.position_lower_limits(), joint.position_upper_limits()
        if not np.all(lo < hi):
            raise ModelError(f"robot model {model_path}: joint {name!r} has position limits "
                             f"{lo} ≥ {hi}")
        effort = plant.GetJointActuatorByName(name, instance).effort_limit()
        if not effort > 0:
            raise ModelError(f"robot model {model_path}: actuator {name!r} has effort limit "
                             f"{effort}; it must be positive")


@dataclasses.dataclass(frozen=True)
class StateLayout:
    """Indices into the plant state x = [q; v] for the canonical joint order."""

    q_joints: np.ndarray  # into q
    v_joints: np.ndarray  # into v
    nq: int
    nv: int
    actuated_joints: np.ndarray  # actuator k drives canonical joint actuated_joints[k]
    floating: bool  # False when the torso is welded to the world (robot hung in the air)

    @classmethod
    def of(cls, plant: MultibodyPlant) -> "StateLayout":
        q = np.array([plant.GetJointByName(n).position_start() for n in JOINT_NAMES])
        v = np.array([plant.GetJointByName(n).velocity_start() for n in JOINT_NAMES])
        # The desired-state port is ordered by actuator index; map canonical order onto it.
        order = []
        for k in plant.GetJointActuatorIndices():
            order.append(JOINT_NAMES.index(plant.get_joint_actuator(k).joint().name()))
        floating = plant.GetBodyByName(BASE_BODY).is_floating_base_body()
        return cls(q, v, plant.num_positions(), plant.num_velocities(), np.array(order), floating)


def lowest_foot_point(plant: MultibodyPlant, scene_graph, context, feet) -> float:
    """The height of the lowest point of the feet's collision geometry (a sphere's bottom, or
    another shape's origin) in a plant context; inf if they have none."""
    inspector = scene_graph.model_inspector()
    lowest = np.inf
    for foot in feet:
        body = plant.GetBodyByName(foot)
        X_WF = plant.EvalBodyPoseInWorld(context, body)
        for gid in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(gid)
            radius = shape.radius() if isinstance(shape, Sphere) else 0.0
            p_W = X_WF.multiply(inspector.GetPoseInFrame(gid).translation())
            lowest = min(lowest, p_W[2] - radius)
    return lowest


def standing_positions(plant: MultibodyPlant, scene_graph, joint_angles) -> np.ndarray:
    """Generalized positions with the given canonical joint angles, torso upright at the origin,
    lowered until the lowest foot collision sphere touches the ground (z = 0)."""
    context = plant.CreateDefaultContext()
    layout = StateLayout.of(plant)
    q = plant.GetPositions(context)
    q[layout.q_joints] = joint_angles
    if layout.floating:
        q[6] = 0.0
    plant.SetPositions(context, q)
    lowest = lowest_foot_point(plant, scene_graph, context, FOOT_BODIES)
    if not np.isfinite(lowest):
        raise ModelError("the feet have no collision geometry")
    if layout.floating:
        q[6] = -lowest
    return q
