"""Renders Ranger Max standing (RenderEngineVtk, headless) to a PNG for docs/model.md."""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from pydrake.geometry import (  # noqa: E402
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform, RollPitchYaw  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402
from pydrake.systems.sensors import CameraInfo, RgbdSensor  # noqa: E402

from ferl_drake.control.feedforward import FeedforwardParams, feedforward_angles  # noqa: E402
from ferl_drake.model import add_ranger_max, standing_positions  # noqa: E402


def render(views, size=(560, 420)):
    builder = DiagramBuilder()
    plant, scene_graph = add_ranger_max(builder)
    scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    h, w = size
    core = RenderCameraCore("vtk", CameraInfo(w, h, np.pi / 4.5), ClippingRange(0.1, 10.0),
                            RigidTransform())
    sensors = []
    for name, X_WC in views:
        s = builder.AddSystem(RgbdSensor(
            parent_id=scene_graph.world_frame_id(), X_PB=X_WC,
            color_camera=ColorRenderCamera(core, False),
            depth_camera=DepthRenderCamera(core, DepthRange(0.1, 9.9))))
        builder.Connect(scene_graph.get_query_output_port(), s.query_object_input_port())
        sensors.append((name, s))
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    q = standing_positions(plant, scene_graph, feedforward_angles(0, 0.2, 0.4, FeedforwardParams()))
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), q)
    images = []
    for name, s in sensors:
        img = s.color_image_output_port().Eval(s.GetMyContextFromRoot(ctx))
        images.append((name, np.array(img.data)[:, :, :3]))
    return images


def camera(eye, target):
    """Camera pose looking from `eye` at `target` (Drake camera: +z forward, +y down)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    from pydrake.math import RotationMatrix

    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), eye)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="docs/figures/ranger_max.png")
    args = ap.parse_args()
    target = [0, 0, 0.75]
    views = [("front (x toward camera)", camera([3.0, 0, 2.0], target)),
             ("side (left leg toward camera)", camera([0, 3.0, 2.0], target)),
             ("three-quarter", camera([2.2, 2.0, 2.2], target))]
    images = render(views)
    fig, axes = plt.subplots(1, len(images), figsize=(3.6 * len(images), 5.2))
    for ax, (name, img) in zip(axes, images):
        ax.imshow(img)
        ax.set_title(name, fontsize=10)
        ax.axis("off")
    fig.suptitle("Ranger Max model (left lift at its top: red = left leg, green = right)")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
