"""Domain options of an env: link masses and inertias, PD gains, pushes (per env or per reset).

Friction and PD gains are plant settings (``PlantOptions.effective_friction``, ``kp``, ``kd``:
geometry properties are fixed when the plant is built, and pydrake 1.51 binds no per-context PD
gain setter); these options are context parameters and inputs, so they change between
episodes without rebuilding anything — for domain randomization during training and
sim-to-sim checks of a trained policy (docs/env.md#domain-options).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import SpatialInertia

TORSO = "torso"


@dataclasses.dataclass(frozen=True)
class Push:
    """A constant force (N, world frame) on the torso's centre of mass from ``start`` (s
    after the reset) for ``duration`` s; its impulse is force × duration."""

    force: tuple[float, float, float]
    start: float = 1.0
    duration: float = 0.1

    def __post_init__(self):
        if not (isinstance(self.force, (tuple, list)) and len(self.force) == 3
                and all(_number(f) for f in self.force)):
            raise ValueError(f"Push.force must be 3 finite numbers (N), got {self.force!r}")
        if not (_number(self.start) and _number(self.duration) and self.start >= 0
                and self.duration > 0):
            raise ValueError(f"Push needs start >= 0 and duration > 0 (s), got {self.start}, "
                             f"{self.duration}")


@dataclasses.dataclass(frozen=True)
class DomainOptions:
    """``mass_scale``: every link's mass (inertia scales with it); ``torso_mass_scale``: the
    torso's on top; ``inertia_scale``: every link's rotational inertia about its centre of mass
    (mass kept); ``push``: a Push."""

    mass_scale: float = 1.0
    torso_mass_scale: float = 1.0
    inertia_scale: float = 1.0
    push: Push | None = None

    def __post_init__(self):
        for name in ("mass_scale", "torso_mass_scale", "inertia_scale"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.2 <= v <= 5.0):
                raise ValueError(f"DomainOptions.{name} must be in [0.2, 5], got {v!r}")
        if self.push is not None and not isinstance(self.push, Push):
            raise ValueError(f"DomainOptions.push must be a Push, got {self.push!r}")

    @classmethod
    def coerce(cls, value) -> "DomainOptions":
        """A DomainOptions from itself, None or a mapping (a reset option); errors name keys."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if not isinstance(value, dict):
            raise ValueError(f"domain must be a DomainOptions or a mapping, got {value!r}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(value) - names)
        if unknown:
            raise ValueError(f"unknown domain options {unknown}; known: {sorted(names)}")
        value = dict(value)
        if isinstance(value.get("push"), dict):
            push = value["push"]
            fields = {f.name for f in dataclasses.fields(Push)}
            if set(push) - fields or "force" not in push:
                raise ValueError(f"a push takes {sorted(fields)} (force required), got "
                                 f"{sorted(map(str, push))}")
            force = push["force"]
            value["push"] = Push(**{**push, "force": tuple(force) if isinstance(
                force, (list, tuple)) else force})
        return cls(**value)


def _number(x) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool) \
        and math.isfinite(x)


class DomainApplier:
    """Applies DomainOptions to a context of one FERL diagram (what it changes, it restores
    from the plant's defaults, so options never accumulate over resets). `base`: the body
    ``torso_mass_scale`` and pushes act on (Ranger Max's torso, or a spec robot's base body),
    pushed at its centre of mass; the bodies scaled are those of its model instance."""

    def __init__(self, fd, base: str = TORSO):
        plant = self.plant = fd.plant
        body = plant.GetBodyByName(base)
        self.bodies = [plant.get_body(i) for i in plant.GetBodyIndices(body.model_instance())]
        self.defaults = {b.index(): b.default_spatial_inertia() for b in self.bodies}
        self.force_port = fd.diagram.GetInputPort("applied_spatial_force")
        self.torso = body.index()
        self.com = np.array(self.defaults[self.torso].get_com())

    def apply(self, root_context, options: DomainOptions) -> None:
        pc = self.plant.GetMyMutableContextFromRoot(root_context)
        for body in self.bodies:
            M = self.defaults[body.index()]
            scale = options.mass_scale * (options.torso_mass_scale
                                          if body.index() == self.torso else 1.0)
            com = M.get_com()
            I_com = M.Shift(com).CalcRotationalInertia()  # about the centre of mass
            body.SetSpatialInertiaInBodyFrame(pc, SpatialInertia.MakeFromCentralInertia(
                M.get_mass() * scale, com, I_com * (scale * options.inertia_scale)))

    def push_forces(self, options: DomainOptions, t: float) -> list:
        """The applied spatial forces at time t (an empty list outside the push)."""
        p = options.push
        if p is None or not (p.start <= t < p.start + p.duration):
            return []
        f = ExternallyAppliedSpatialForce()
        f.body_index = self.torso
        f.p_BoBq_B = self.com
        f.F_Bq_W = SpatialForce(np.zeros(3), np.array(p.force, float))
        return [f]


@dataclasses.dataclass(frozen=True)
class Randomization:
    """Domain randomization during training: each reset draws a DomainOptions (uniform, from
    the env's own seeded generator, so a seeded reset is reproducible). ``mass``,
    ``torso_mass``: ± fraction of every link's / the torso's mass; ``push_probability``: the
    chance of a push in an episode, of a horizontal force up to ``push_force`` N in a uniform
    direction for ``push_duration`` s, starting uniformly in ``push_window`` s. All zero (the
    default): no randomization, the paper's setting."""

    mass: float = 0.0
    torso_mass: float = 0.0
    push_probability: float = 0.0
    push_force: float = 0.0
    push_duration: float = 0.1
    push_window: tuple[float, float] = (1.0, 8.0)

    def __post_init__(self):
        for name, hi in (("mass", 0.5), ("torso_mass", 0.5), ("push_probability", 1.0)):
            v = getattr(self, name)
            if not (_number(v) and 0 <= v <= hi):
                raise ValueError(f"randomization.{name} must be in [0, {hi}], got {v!r}")
        if not (_number(self.push_force) and 0 <= self.push_force <= 2000):
            raise ValueError(f"randomization.push_force must be in [0, 2000] N, got "
                             f"{self.push_force!r}")
        if not (_number(self.push_duration) and 0 < self.push_duration <= 1):
            raise ValueError(f"randomization.push_duration must be in (0, 1] s, got "
                             f"{self.push_duration!r}")
        w = self.push_window
        if not (len(w) == 2 and all(_number(x) for x in w) and 0 <= w[0] <= w[1]):
            raise ValueError(f"randomization.push_window must be (start, end) s with "
                             f"0 <= start <= end, got {w!r}")

    @property
    def active(self) -> bool:
        return bool(self.mass or self.torso_mass or (self.push_probability and self.push_force))

    def sample(self, rng: np.random.Generator) -> DomainOptions:
        """One episode's DomainOptions."""
        mass = 1.0 + rng.uniform(-self.mass, self.mass)
        torso = 1.0 + rng.uniform(-self.torso_mass, self.torso_mass)
        push = None
        if self.push_force and rng.uniform() < self.push_probability:
            angle, size = rng.uniform(0, 2 * math.pi), rng.uniform(0, self.push_force)
            push = Push(force=(size * math.cos(angle), size * math.sin(angle), 0.0),
                        start=float(rng.uniform(*self.push_window)),
                        duration=self.push_duration)
        return DomainOptions(mass_scale=mass, torso_mass_scale=torso, push=push)


def randomized(env, randomization: Randomization):
    """`env` (RangerMaxEnv, possibly wrapped) with a DomainOptions drawn at every reset, from
    the env's generator after the reset's seeding; the draw is ``info["domain"]``."""
    import gymnasium as gym

    class DomainRandomization(gym.Wrapper):
        def reset(self, *, seed=None, options=None):
            if seed is not None:  # seed the generator the draw uses, as the env's reset would
                self.unwrapped._np_random, _ = gym.utils.seeding.np_random(seed)
            domain = randomization.sample(self.unwrapped.np_random)
            options = dict(options or {})
            options.setdefault("domain", domain)
            obs, info = self.env.reset(seed=None, options=options)
            info["domain"] = options["domain"]
            return obs, info

    return DomainRandomization(env)


@dataclasses.dataclass(frozen=True)
class Starts:
    """Episodes that start along recorded gaits (a curriculum of starts at speed): with
    ``probability`` a reset begins at a state drawn uniformly from the ``rollouts`` (rollout.npz
    files of gait/record.Rollout, e.g. ``ferl analyze``'s), their first ``after`` s (the start
    from rest) and anything after a fall left out; else from rest. None of it by default."""

    rollouts: tuple[str, ...] = ()
    probability: float = 0.0
    after: float = 2.5

    def __post_init__(self):
        if not (_number(self.probability) and 0 <= self.probability <= 1):
            raise ValueError(f"starts.probability must be in [0, 1], got {self.probability!r}")
        if not (_number(self.after) and self.after >= 0):
            raise ValueError(f"starts.after must be >= 0 s, got {self.after!r}")
        if self.probability > 0 and not self.rollouts:
            raise ValueError("starts.probability > 0 needs starts.rollouts (rollout.npz files)")

    @property
    def active(self) -> bool:
        return self.probability > 0

    def states(self) -> list[dict]:
        """Every usable recorded state, as the env's reset option ``start``; ValueError naming
        a file that is not a rollout."""
        from ferl_drake.gait.record import Rollout, RolloutSchemaError

        out = []
        for path in self.rollouts:
            try:
                r = Rollout.load(path)
            except RolloutSchemaError as e:
                raise ValueError(f"starts.rollouts: {e}") from None
            keep = r.t >= self.after
            if r.fell:
                keep &= r.t < r.fell_at - 1.0  # a second before a fall is already falling
            for i in np.flatnonzero(keep):
                out.append({"base_pose": r.base_pose[i], "base_velocity": r.base_velocity[i],
                            "joint_angles": r.joint_angles[i],
                            "joint_velocities": r.joint_velocities[i], "k_p": int(r.k_p[i]),
                            "t_p": float(r.t_p[i]), "t_step": float(r.t_step[i])})
        if self.active and not out:
            raise ValueError(f"starts.rollouts hold no state after {self.after} s")
        return out


def started_from_records(env, starts: Starts):
    """`env` (RangerMaxEnv, possibly wrapped) whose resets begin, with starts.probability, at
    a recorded state (the reset option ``start``); ``info["start"]`` says which (or None)."""
    import gymnasium as gym

    states = starts.states()

    class RecordedStarts(gym.Wrapper):
        def reset(self, *, seed=None, options=None):
            if seed is not None:
                self.unwrapped._np_random, _ = gym.utils.seeding.np_random(seed)
            rng = self.unwrapped.np_random
            options = dict(options or {})
            index = None
            if rng.uniform() < starts.probability:
                index = int(rng.integers(len(states)))
                options.setdefault("start", states[index])
            obs, info = self.env.reset(seed=None, options=options)
            info["start"] = index
            return obs, info

    return RecordedStarts(env)
