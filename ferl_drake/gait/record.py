"""A rollout record: per control step state, phase and per-foot contact, saved as .npz.

Schema ``ferl_drake.rollout.v1`` (N samples at t = 0, dt, 2 dt, ...):

| field | shape | meaning |
|---|---|---|
| t | (N,) | time (s) |
| base_pose | (N, 7) | torso quaternion (w, x, y, z) and position (x, y, z), world frame |
| base_velocity | (N, 6) | torso angular then linear velocity, world frame |
| joint_angles, joint_velocities | (N, 8) | canonical joint order (ferl_drake.model.JOINT_NAMES) |
| k_p, t_p, t_step | (N,) | feedforward state, phase time (s) and the period it holds (s) |
| contact | (N, 2) bool | left, right foot in contact during the step that ended at t |
| contact_force | (N, 2) | magnitude of the total contact force on each foot (N) |
| foot_position | (N, 2, 3) | ankle (foot frame origin) of each foot, world frame |

Scalars: schema, case, dt, start_height, fell_at (NaN when it did not fall), leg_length.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ferl_drake import atomic
from ferl_drake.contacts import FootContacts
from ferl_drake.control.observation import fell
from ferl_drake.diagram import FerlDiagram, build_diagram
from ferl_drake.model import FOOT_BODIES

SCHEMA = "ferl_drake.rollout.v1"
LEG_LENGTH = 0.96  # m, hip axis to sole (docs/model.md)
ARRAYS = {
    "t": (1,), "base_pose": (7,), "base_velocity": (6,), "joint_angles": (8,),
    "joint_velocities": (8,), "k_p": (1,), "t_p": (1,), "t_step": (1,), "contact": (2,),
    "contact_force": (2,), "foot_position": (2, 3),
}


class RolloutSchemaError(ValueError):
    """A rollout file does not follow the ferl_drake.rollout.v1 schema."""


@dataclasses.dataclass
class Rollout:
    t: np.ndarray
    base_pose: np.ndarray
    base_velocity: np.ndarray
    joint_angles: np.ndarray
    joint_velocities: np.ndarray
    k_p: np.ndarray
    t_p: np.ndarray
    t_step: np.ndarray
    contact: np.ndarray
    contact_force: np.ndarray
    foot_position: np.ndarray
    case: str = ""
    dt: float = 0.01
    start_height: float = float("nan")
    fell_at: float = float("nan")
    leg_length: float = LEG_LENGTH

    @property
    def vx(self) -> np.ndarray:
        return self.base_velocity[:, 3]

    @property
    def base_height(self) -> np.ndarray:
        return self.base_pose[:, 6]

    @property
    def fell(self) -> bool:
        return bool(np.isfinite(self.fell_at))

    def window(self, t0: float, t1: float | None = None) -> "Rollout":
        """The samples with t0 <= t < t1 (all fields sliced alike)."""
        t1 = np.inf if t1 is None else t1
        m = (self.t >= t0 - 1e-9) & (self.t < t1 - 1e-9)
        arrays = {k: getattr(self, k)[m] for k in ARRAYS}
        return dataclasses.replace(self, **arrays)

    def save(self, path: str | Path) -> None:
        with atomic.atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, schema=SCHEMA, case=self.case, dt=self.dt,
                                start_height=self.start_height, fell_at=self.fell_at,
                                leg_length=self.leg_length,
                                **{k: getattr(self, k) for k in ARRAYS})

    @classmethod
    def load(cls, path: str | Path) -> "Rollout":
        path = Path(path)
        if not path.is_file():
            raise RolloutSchemaError(f"rollout file not found: {path}")
        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise RolloutSchemaError(f"{path} is not an .npz rollout: {e}") from None
        with data:
            if "schema" not in data or str(data["schema"]) != SCHEMA:
                raise RolloutSchemaError(f"{path} is not a {SCHEMA} file")
            missing = [k for k in ARRAYS if k not in data]
            if missing:
                raise RolloutSchemaError(f"{path} lacks the fields {missing}")
            n = len(data["t"])
            fields = {}
            for k, tail in ARRAYS.items():
                a = data[k]
                want = (n,) if tail == (1,) else (n, *tail)
                if a.shape != want:
                    raise RolloutSchemaError(
                        f"{path}: field {k} has shape {a.shape}, expected {want}")
                fields[k] = a
            return cls(**fields, case=str(data["case"]), dt=float(data["dt"]),
                       start_height=float(data["start_height"]),
                       fell_at=float(data["fell_at"]), leg_length=float(data["leg_length"]))


def replay_meshcat():
    """A Meshcat that records: pass it to build_diagram, then write_replay after simulating."""
    from pydrake.geometry import Meshcat

    meshcat = Meshcat()
    meshcat.SetCameraPose([2.5, -3.0, 1.4], [0.0, 0.0, 0.7])
    meshcat.StartRecording(frames_per_second=50.0)
    return meshcat


def write_replay(meshcat, path: str | Path, follow: "Rollout | None" = None) -> None:
    """Ends the recording and writes it as one self-contained HTML file (atomically).

    ``follow``: the rollout recorded with it — the replay then keeps the robot in view for its
    whole length: the scene (robot and ground) is shifted back by the torso's horizontal
    position at every frame, so the camera travels with the robot (a tracking shot; the
    viewer's camera target cannot be animated).
    """
    meshcat.StopRecording()
    if follow is not None:
        from pydrake.math import RigidTransform

        animation = meshcat.get_mutable_recording()
        fps = animation.frames_per_second()
        for t in np.arange(0.0, follow.t[-1] + 1e-9, 1.0 / fps):
            i = int(np.argmin(np.abs(follow.t - t)))
            x, y = follow.base_pose[i, 4], follow.base_pose[i, 5]
            animation.SetTransform(int(round(t * fps)), "/drake",
                                   RigidTransform([-x, -y, 0.0]))
    meshcat.PublishRecording()
    atomic.write_text(path, meshcat.StaticHtml())


def record(fd: FerlDiagram | None = None, *, case: str = "ferl_fixed", feedback=None,
           seconds: float = 10.0, stop_on_fall: bool = False, context=None,
           meshcat=None, on_step=None) -> Rollout:
    """Simulates a FERL diagram from the θ1 crouch (or from `context`) and records it.

    `fd` is a built diagram (any feedback: policy, feedforward only, a user's controller), or
    None to build one from `case` and `feedback`. `on_step(k, root_context)` runs before each
    step (disturbances). Requires contact geometry on both feet.
    """
    if fd is None:
        fd = build_diagram(case, feedback=feedback, meshcat=meshcat)
    plant = fd.plant
    for foot in FOOT_BODIES:
        if not plant.GetCollisionGeometriesForBody(plant.GetBodyByName(foot)):
            raise ValueError(f"{foot} has no collision geometry: contacts cannot be recorded")
    if context is None:
        context = fd.create_context()
    pc = plant.GetMyMutableContextFromRoot(context)
    start_height = float(plant.GetPositions(pc)[6]) if fd.layout.floating else float("nan")
    sim = fd.simulator(context)
    sim.Initialize()
    contacts = FootContacts(plant)
    machine = fd.feedforward.machine.GetMyContextFromRoot(context)
    feet = [plant.GetBodyByName(n) for n in FOOT_BODIES]
    layout = fd.layout
    dt = fd.feedforward.period
    n = int(round(seconds / dt))
    t0 = context.get_time()
    rows = {k: [] for k in ARRAYS}
    fell_at = float("nan")
    for k in range(n + 1):
        if k:
            if on_step is not None:
                on_step(k - 1, context)
            sim.AdvanceTo(t0 + k * dt)
        q, v = plant.GetPositions(pc), plant.GetVelocities(pc)
        ff = machine.get_discrete_state_vector().value()
        forces = contacts.forces(pc)
        rows["t"].append(context.get_time())
        if layout.floating:
            rows["base_pose"].append(q[:7].copy())
            rows["base_velocity"].append(v[:6].copy())
        else:
            rows["base_pose"].append(np.r_[1.0, 0, 0, 0, 0, 0, np.nan])
            rows["base_velocity"].append(np.zeros(6))
        rows["joint_angles"].append(q[layout.q_joints])
        rows["joint_velocities"].append(v[layout.v_joints])
        rows["k_p"].append(ff[0])
        rows["t_p"].append(ff[1])
        rows["t_step"].append(ff[2])
        rows["contact"].append(forces > 0)
        rows["contact_force"].append(forces)
        rows["foot_position"].append(
            np.array([plant.EvalBodyPoseInWorld(pc, b).translation() for b in feet]))
        if layout.floating and not np.isfinite(fell_at) and fell(q[6], start_height):
            fell_at = context.get_time() - t0
            if stop_on_fall:
                break
    arrays = {k: np.array(v) for k, v in rows.items()}
    arrays["t"] = arrays["t"] - t0
    return Rollout(**arrays, case=fd.case.name, dt=dt, start_height=start_height,
                   fell_at=fell_at)


def record_longest(fd: FerlDiagram, seconds: float, tries: int = 8) -> tuple[Rollout, str]:
    """A `seconds`-long rollout of a diagram from the nominal crouch; if it falls, also from
    noisy starts (±0.01 rad on every joint, seeds 1..tries), keeping the longest. Returns the
    rollout and where it started ("nominal" or "seed k")."""
    best, start = record(fd, seconds=seconds, stop_on_fall=True), "nominal"
    for seed in range(1, tries + 1):
        if not best.fell:
            break
        ctx = fd.create_context()
        q = fd.start_positions()
        q[fd.layout.q_joints] += np.random.default_rng(seed).uniform(-0.01, 0.01, 8)
        fd.plant.SetPositions(fd.plant.GetMyMutableContextFromRoot(ctx), q)
        r = record(fd, seconds=seconds, context=ctx, stop_on_fall=True)
        if (not r.fell) or r.fell_at > best.fell_at:
            best, start = r, f"seed {seed}"
    return best, start
