"""Headless snapshots of Ranger Max (Drake's RenderEngineVtk) for pictures and filmstrips."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from ferl_drake.model import add_ranger_max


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

    def __init__(self, width=320, height=400, fov_y=np.pi / 4.5):
        builder = DiagramBuilder()
        self.plant, self.scene_graph = add_ranger_max(builder)
        self.scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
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
