"""Push recovery: the largest impulse on the torso a closed loop survives, by phase and direction.

A push is a constant force on the torso's centre of mass (ExternallyAppliedSpatialForce through
the diagram's ``applied_spatial_force`` input) for `duration` seconds, starting at the middle
of a chosen feedforward state after a warm-up. "Survived" means the torso stays above the fall
threshold for `hold` seconds after the push. The largest survived impulse is found by
bisection.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce

from ferl_drake.gait.record import record

DIRECTIONS = {"forward": (1, 0, 0), "backward": (-1, 0, 0), "left": (0, 1, 0),
              "right": (0, -1, 0)}


@dataclasses.dataclass
class PushResult:
    direction: str
    phase: int  # feedforward state at the push
    max_impulse: float  # N·s survived (0: even the smallest push, or none, falls)
    resolution: float
    reason: str


class Pusher:
    """on_step callback: applies the push when the feedforward reaches the chosen phase."""

    def __init__(self, fd, direction, impulse, phase, warmup, duration):
        self.fd, self.phase, self.warmup, self.duration = fd, phase, warmup, duration
        f = np.array(DIRECTIONS[direction], float) * impulse / duration
        push = ExternallyAppliedSpatialForce()
        torso = fd.plant.GetBodyByName("torso")
        push.body_index = torso.index()
        push.p_BoBq_B = np.array(torso.default_com())  # at the model's centre of mass
        push.F_Bq_W = SpatialForce(np.zeros(3), f)
        self.push, self.start, self.done = push, None, False
        self.port = fd.diagram.GetInputPort("applied_spatial_force")
        self.machine = fd.feedforward.machine

    def __call__(self, k, context):
        t = context.get_time()
        if self.start is None and t >= self.warmup:
            k_p, t_p, t_step = self.machine.GetMyContextFromRoot(context) \
                .get_discrete_state_vector().value()
            lift = int(k_p) in (0, 2)
            half = 0.5 * (t_step if lift else self.fd.feedforward.params.double_stance_fraction
                          * t_step)
            if int(k_p) == self.phase and t_p >= half - 1e-9:
                self.start = t
        active = self.start is not None and t < self.start + self.duration - 1e-9
        self.port.FixValue(context, [self.push] if active else [])


def survives(fd, direction, impulse, phase, warmup=2.0, duration=0.1, hold=5.0):
    pusher = Pusher(fd, direction, impulse, phase, warmup, duration)
    r = record(fd, seconds=warmup + 1.5 + duration + hold, stop_on_fall=True, on_step=pusher)
    if pusher.start is None:
        return (not r.fell), "the phase never came (the robot fell before the push)" \
            if r.fell else "the phase never came"
    if r.fell and r.fell_at < pusher.start:
        return False, f"fell at {r.fell_at:.2f} s, before the push"
    ok = not r.fell or r.fell_at > pusher.start + duration + hold
    return ok, "" if ok else f"fell {r.fell_at - pusher.start:.2f} s after the push"


def largest_push(fd, direction="forward", phase=0, max_impulse=150.0, iterations=6,
                 **kw) -> PushResult:
    ok, why = survives(fd, direction, 0.0, phase, **kw)
    if not ok:
        return PushResult(direction, phase, 0.0, max_impulse / 2 ** iterations,
                          f"falls without a push ({why})")
    lo, hi = 0.0, max_impulse
    if survives(fd, direction, hi, phase, **kw)[0]:
        return PushResult(direction, phase, hi, 0.0, f"survives the largest push tried ({hi})")
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if survives(fd, direction, mid, phase, **kw)[0]:
            lo = mid
        else:
            hi = mid
    return PushResult(direction, phase, lo, hi - lo, "bisection")


def push_table(fd, directions=("forward", "backward", "left", "right"), phases=(0, 1, 2, 3),
               **kw) -> list[PushResult]:
    return [largest_push(fd, d, p, **kw) for d in directions for p in phases]
