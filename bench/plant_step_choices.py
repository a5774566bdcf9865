"""Cost and accuracy of the plant-step choices (solver, step, collision sets), on one core.

    python bench/plant_step_choices.py [--out docs/PERFORMANCE.md]

Each variant steps the plant alone through the same motion (the feedforward stepping in place on
the ground, reset every 1.5 s, so stance, swing, falls and impacts all occur), interleaved in
blocks; accuracy is the fall time and largest penetration of the feedforward-only fall against a
0.001 s reference.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from ferl_drake.control.feedforward import FeedforwardParams, advance_phase, feedforward_angles
from ferl_drake.diagram import build_diagram, hold_still_feedback
from ferl_drake.model import MODEL_PATH, PlantOptions, add_ranger_max, standing_positions

sys.path.insert(0, str(Path(__file__).parent))
from env_throughput import write_section

P = FeedforwardParams()


def variant_sdf(**overrides) -> str:
    """An SDF from the generator with some of its module constants replaced."""
    gen = Path(MODEL_PATH).with_name("generate_ranger_max.py")
    spec = importlib.util.spec_from_file_location("gen", gen)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for k, v in overrides.items():
        setattr(mod, k, v)
    f = tempfile.NamedTemporaryFile("w", suffix=".sdf", delete=False)
    f.write(mod.sdf_text())
    f.close()
    return f.name


class PlantLoop:
    def __init__(self, options=PlantOptions(), model=MODEL_PATH, no_self_collision=False):
        builder = DiagramBuilder()
        self.plant, sg = add_ranger_max(builder, options, model)
        if no_self_collision:
            robot = self.plant.GetModelInstanceByName("ranger_max")
            ids = [g for b in self.plant.GetBodyIndices(robot)
                   for g in self.plant.GetCollisionGeometriesForBody(self.plant.get_body(b))]
            sg.collision_filter_manager().Apply(
                CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids)))
        self.q0 = standing_positions(self.plant, sg, feedforward_angles(1, 0.0, 0.4, P))
        port = self.plant.get_desired_state_input_port(
            self.plant.GetModelInstanceByName("ranger_max"))
        builder.ExportInput(port, "desired_state")
        diagram = builder.Build()
        self.context = diagram.CreateDefaultContext()
        self.fixed = diagram.get_input_port(0).FixValue(self.context, np.zeros(16))
        self.pc = self.plant.GetMyMutableContextFromRoot(self.context)
        self.sim = Simulator(diagram, self.context)
        self.dt = options.time_step
        self.desired = []
        k_p, t_p = 0, 0.0
        for _ in range(150):  # one 1.5 s episode of feedforward targets, per 0.01 s
            xd = np.zeros(16)
            xd[:8] = feedforward_angles(k_p, t_p, 0.4, P)
            self.desired.append(xd)
            k_p, t_p = advance_phase(k_p, t_p, 0.4, 0.01, P)
        self.k = 0
        self._reset()

    def _reset(self):
        self.plant.SetPositions(self.pc, self.q0)
        self.plant.SetVelocities(self.pc, np.zeros(self.plant.num_velocities()))
        self.context.SetTime(0.0)
        self.sim.Initialize()

    def run(self, n):
        t0 = time.perf_counter()
        for _ in range(n):
            i = self.k % 150
            self.fixed.GetMutableData().get_mutable_value().SetFromVector(self.desired[i])
            self.sim.AdvanceTo((i + 1) * 0.01)
            self.k += 1
            if self.k % 150 == 0:
                self._reset()
        return (time.perf_counter() - t0) / n * 1e6


def accuracy(options: PlantOptions, model=MODEL_PATH):
    fd = build_diagram("ferl_fixed", feedback=hold_still_feedback(), plant_options=options,
                       model_path=model)
    ctx = fd.diagram.CreateDefaultContext()
    pc = fd.plant.GetMyMutableContextFromRoot(ctx)
    q0 = standing_positions(fd.plant, fd.scene_graph, feedforward_angles(1, 0.0, 0.4, P))
    fd.plant.SetPositions(pc, q0)
    sim = Simulator(fd.diagram, ctx)
    sim.Initialize()
    sg_ctx = fd.scene_graph.GetMyContextFromRoot(ctx)
    query = fd.scene_graph.get_query_output_port()
    pen, fall = 0.0, None
    for k in range(1, 301):
        sim.AdvanceTo(k * 0.01)
        for p in query.Eval(sg_ctx).ComputePointPairPenetration():
            pen = max(pen, p.depth)
        if fall is None and fd.plant.GetPositions(pc)[6] < q0[6] - 0.4:
            fall = k * 0.01
    return fall, pen


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=15)
    ap.add_argument("--out", default="docs/PERFORMANCE.md")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    no_limits = variant_sdf(LIMITS={k: (-1e30, 1e30) for k in
                                    ("hip_roll", "hip_pitch", "knee", "ankle")})
    variants = {
        "default: lagged, 0.01 s": (PlantOptions(), MODEL_PATH, False),
        "sap, 0.01 s": (PlantOptions(discrete_contact_approximation="sap"), MODEL_PATH, False),
        "similar, 0.01 s": (PlantOptions(discrete_contact_approximation="similar"), MODEL_PATH,
                            False),
        "lagged, 0.005 s": (PlantOptions(time_step=0.005), MODEL_PATH, False),
        "lagged, 0.0025 s (robust candidate G)": (PlantOptions(time_step=0.0025), MODEL_PATH,
                                                  False),
        "lagged, 0.001 s (reference)": (PlantOptions(time_step=0.001), MODEL_PATH, False),
        "no self-collision": (PlantOptions(), MODEL_PATH, True),
        "no joint limits": (PlantOptions(), no_limits, False),
    }
    loops = {k: PlantLoop(o, m, f) for k, (o, m, f) in variants.items()}
    times = {k: [] for k in loops}
    for _ in range(args.blocks):
        for k, loop in loops.items():
            times[k].append(loop.run(50))
    rows = ["| plant variant | µs per 0.01 s of simulated time | vs default | feedforward-only "
            "fall at (s) | largest penetration (mm) |", "|---|---|---|---|---|"]
    base = float(np.median(times["default: lagged, 0.01 s"]))
    for k, (o, m, f) in variants.items():
        med = float(np.median(times[k]))
        if f:  # accuracy() builds the standard diagram, which keeps self-collision
            acc = "n/a | n/a"
        else:
            fall, pen = accuracy(o, m)
            acc = f"{'no fall' if fall is None else format(fall, '.2f')} | {pen * 1000:.1f}"
        rows.append(f"| {k} | {med:.0f} | {med / base:.2f} | {acc} |")
        print(rows[-1], flush=True)
    text = "\n".join(rows)
    print(text)
    if not args.no_write:
        write_section(Path(args.out), "plant-choices", text, args,
                      command=f"python bench/plant_step_choices.py --blocks {args.blocks}")


if __name__ == "__main__":
    main()
