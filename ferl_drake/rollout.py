"""Closed-loop simulation of a FERL diagram with per-step traces and an optional 3D replay."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator

from ferl_drake.control.feedforward import FeedforwardParams, feedforward_angles
from ferl_drake.control.observation import FALL_DROP
from ferl_drake.diagram import build_diagram
from ferl_drake.model import FOOT_BODIES, standing_positions


def simulate(case: str, feedback, seconds: float = 10.0, control_period: float = 0.01,
             replay_html: str | Path | None = None, stop_on_fall: bool = False) -> dict:
    """Runs `feedback` (policy file, PolicyFile or system) from the θ1 crouch for `seconds`.

    Returns per-step arrays: t, vx, base_height, k_p, t_p, t_step (the feedforward's held
    period), left/right ankle heights; and `fell_at` (s, or None). With `replay_html` a
    self-contained Meshcat replay (Meshcat.StaticHtml of a recording) is written there.
    """
    meshcat = None
    if replay_html is not None:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
        meshcat.SetCameraPose([2.5, -3.0, 1.4], [0.0, 0.0, 0.7])
    fd = build_diagram(case, feedback=feedback, meshcat=meshcat, control_period=control_period)
    ctx = fd.diagram.CreateDefaultContext()
    pc = fd.plant.GetMyMutableContextFromRoot(ctx)
    q0 = standing_positions(fd.plant, fd.scene_graph,
                            feedforward_angles(1, 0.0, 0.4, FeedforwardParams()))
    fd.plant.SetPositions(pc, q0)
    sim = Simulator(fd.diagram, ctx)
    sim.Initialize()
    obs_port = fd.diagram.GetOutputPort("observation")
    z_port = fd.diagram.GetOutputPort("base_height")
    machine = fd.feedforward.machine.GetMyContextFromRoot(ctx)
    feet = [fd.plant.GetBodyByName(n) for n in FOOT_BODIES]
    keys = ("t", "vx", "base_height", "k_p", "t_p", "t_step", "left_foot_z", "right_foot_z")
    trace = {k: [] for k in keys}
    fell_at = None
    if meshcat is not None:
        meshcat.StartRecording(frames_per_second=50.0)
    n = int(round(seconds / control_period))
    for k in range(n + 1):
        if k:
            sim.AdvanceTo(k * control_period)
        obs = obs_port.Eval(ctx)
        z = z_port.Eval(ctx)[0]
        trace["t"].append(k * control_period)
        trace["vx"].append(obs[7])
        trace["base_height"].append(z)
        trace["k_p"].append(obs[26])
        trace["t_p"].append(obs[27])
        trace["t_step"].append(machine.get_discrete_state_vector().value()[2])
        for name, body in zip(("left_foot_z", "right_foot_z"), feet):
            trace[name].append(fd.plant.EvalBodyPoseInWorld(pc, body).translation()[2])
        if fell_at is None and z < q0[6] - FALL_DROP:
            fell_at = k * control_period
            if stop_on_fall:
                break
    out = {k: np.array(v) for k, v in trace.items()}
    out["fell_at"] = fell_at
    out["start_height"] = float(q0[6])
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        path = Path(replay_html)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(meshcat.StaticHtml())
        os.replace(tmp, path)
    return out
