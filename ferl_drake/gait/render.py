"""Headless snapshots of Ranger Max or any spec robot (Drake's RenderEngineVtk) for pictures,
filmstrips and the envs' render modes."""

from __future__ import annotations

import functools

import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    LightParameter,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from ferl_drake.model import MODEL_PATH, add_ranger_max

# Ground marks: a dark stripe across the walkway every metre, so speed and flight phases read
# in a picture (a plain ground looks like a treadmill). They are render-only geometry (the
# physics' ground is the half space), from x = −10 m to 600 m: any 10-min run at 1 m/s stays
# on them.
STRIPE_PITCH, STRIPE_WIDTH, STRIPE_SPAN = 1.0, 0.25, (-10.0, 600.0)


def add_ground_marks(scene_graph, perception: bool = True) -> int:
    """Anchors the ground stripes in a (finalized plant's) SceneGraph, with the illustration
    role (Meshcat) and, if `perception`, the perception role (RenderEngineVtk cameras);
    returns how many stripes."""
    from pydrake.geometry import (
        Box,
        GeometryInstance,
        IllustrationProperties,
        PerceptionProperties,
        RenderLabel,
    )
    from pydrake.geometry import Rgba as _Rgba

    source = scene_graph.RegisterSource("ground_marks")
    colour = _Rgba(0.35, 0.35, 0.38, 1.0)
    xs = np.arange(STRIPE_SPAN[0], STRIPE_SPAN[1], STRIPE_PITCH)
    for i, x in enumerate(xs):
        gid = scene_graph.RegisterAnchoredGeometry(source, GeometryInstance(
            RigidTransform([x, 0.0, 0.0005]), Box(STRIPE_WIDTH, 8.0, 0.001), f"stripe_{i}"))
        ill = IllustrationProperties()
        ill.AddProperty("phong", "diffuse", colour)
        scene_graph.AssignRole(source, gid, ill)
        if perception:
            per = PerceptionProperties()
            per.AddProperty("phong", "diffuse", colour)
            per.AddProperty("label", "id", RenderLabel.kDontCare)
            scene_graph.AssignRole(source, gid, per)
    return len(xs)


def look_at(eye, target) -> RigidTransform:
    """Camera pose at `eye` looking at `target` (Drake cameras: +z forward, +y down)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), eye)


class Renderer:
    """Renders the robot at given generalized positions from a camera that can move."""

    def __init__(self, width=320, height=400, fov_y=np.pi / 4.5, model_path=MODEL_PATH,
                 ground_marks: bool = True, add_plant=None):
        """:param add_plant: ``add_plant(builder) -> (plant, scene_graph)`` for another robot
            (e.g. robot_diagram.add_spec_plant); None: Ranger Max from ``model_path``"""
        builder = DiagramBuilder()
        self.plant, self.scene_graph = _plant(builder, model_path, add_plant)
        # Light from above in the world frame, plus a weak headlight: the default headlight
        # alone grazes a horizontal ground and renders it nearly black.
        lights = [LightParameter(type="directional", frame="world", direction=[0.3, 0.4, -1.0],
                                 intensity=1.0),
                  LightParameter(type="directional", frame="camera", direction=[0, 0, 1],
                                 intensity=0.35)]
        self.scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams(
            lights=lights)))
        if ground_marks:
            add_ground_marks(self.scene_graph)
        core = RenderCameraCore("vtk", CameraInfo(width, height, fov_y),
                                ClippingRange(0.1, 30.0), RigidTransform())
        self.sensor = builder.AddSystem(RgbdSensor(
            parent_id=self.scene_graph.world_frame_id(), X_PB=RigidTransform(),
            color_camera=ColorRenderCamera(core, False),
            depth_camera=DepthRenderCamera(core, DepthRange(0.1, 29.9))))
        builder.Connect(self.scene_graph.get_query_output_port(),
                        self.sensor.query_object_input_port())
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.pc = self.plant.GetMyMutableContextFromRoot(self.context)
        self.sc = self.sensor.GetMyMutableContextFromRoot(self.context)

    def render(self, q, eye, target) -> np.ndarray:
        """An RGB image (H, W, 3) of the robot at positions `q`, seen from `eye`."""
        self.plant.SetPositions(self.pc, q)
        self.sensor.SetX_PB(self.sc, look_at(eye, target))  # X_PB is a context parameter
        img = self.sensor.color_image_output_port().Eval(self.sc)
        return np.array(img.data)[:, :, :3].copy()

    def render_following(self, q, base: int = 4, height: float = 0.65) -> np.ndarray:
        """The robot at `q` from its left side, the camera following the base, whose x and y
        are q[base], q[base + 1], aimed at `height` above the ground."""
        x, y = float(q[base]), float(q[base + 1])
        return self.render(q, eye=(x + 0.4, y - 3.4, 1.1), target=(x, y, height))


class Viewer:
    """Meshcat showing the robot at given positions (gymnasium's "human" render mode): a
    visual-only copy of the model, so the simulated diagram is not changed."""

    def __init__(self, model_path=MODEL_PATH, meshcat=None, add_plant=None):
        from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams

        builder = DiagramBuilder()
        self.plant, scene_graph = _plant(builder, model_path, add_plant)
        add_ground_marks(scene_graph, perception=False)
        self.meshcat = meshcat or Meshcat()
        self.visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, self.meshcat, MeshcatVisualizerParams())
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.pc = self.plant.GetMyMutableContextFromRoot(self.context)

    @property
    def url(self) -> str:
        return self.meshcat.web_url()

    def show(self, q) -> None:
        self.plant.SetPositions(self.pc, q)
        self.diagram.ForcedPublish(self.context)


def _plant(builder, model_path, add_plant):
    """(plant, scene_graph) of the robot to draw: `add_plant`'s, or Ranger Max's."""
    return (add_plant or functools.partial(add_ranger_max, model_path=model_path))(builder)
