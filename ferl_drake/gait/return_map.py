"""A Poincaré return map for any Drake system, continuous, hybrid or discrete-time.

    P = ReturnMap(system, guard, embed, project, direction=+1)
    x1, T = P(x0)          # section coordinates at the next crossing, and the time it took

The section is where `guard(context)` crosses zero in `direction` (+1: from below, −1: from
above, 0: either). `embed(x, context)` writes section coordinates into a context (reset to
the default state and time 0 first), `project(context)` reads them back. The map simulates
with Drake's Simulator in `step`-long pieces and watches the guard:

- continuous state: a crossing is bracketed between two pieces and located by bisection on
  time, re-simulating from the bracket's start, until the bracket is shorter than
  `time_tolerance`; the state returned is at the bracket's end, just past the section. A
  guard may also jump at a reset (e.g. a foot's position when the stance foot changes):
  bisection then converges on the time Drake's witness function put the reset, and the
  pending reset is applied (`Simulator.AdvancePendingEvents`) before projecting — so the
  section can be "just after the impact" with no hand-written monitor or reset code.
- discrete-time state only (a MultibodyPlant with a time step): the state exists at samples,
  so the crossing is the first sample past the section — exact, no bisection; use the
  system's period as `step`.

Budgets per call: `max_time` of simulated time (NoCrossing), `max_seconds` of wall time
(BudgetExhausted); `abort(context)` returning a reason stops early (a fall) with NoCrossing;
`crossing=k` returns at the k-th crossing (the map P^k, for period-k orbits).
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np
from pydrake.systems.analysis import Simulator


class NoCrossing(RuntimeError):
    """The trajectory from this state never reached the section (it fell, timed out, or the
    plant could not be stepped from it: StepFailed)."""


class StepFailed(NoCrossing):
    """The simulator raised while stepping from this state (e.g. the contact solver's
    "Call to Solve() failed" at a perturbed state deep in the ground): no crossing follows,
    which is how an orbit search or a Jacobian treats it, instead of ending the analysis."""


class BudgetExhausted(RuntimeError):
    """A wall-clock or evaluation budget ran out."""


class PieceChanged(RuntimeError):
    """A piecewise-smooth map left the smooth piece it was in (e.g. a stride's tick counts
    changed) where the computation needs one piece: a derivative, a Newton step."""


def _advance(sim, t: float) -> None:
    """sim.AdvanceTo(t), a failure of the step itself raised as StepFailed."""
    try:
        sim.AdvanceTo(t)
    except RuntimeError as e:  # Drake's solver errors reach Python as RuntimeError
        raise StepFailed(f"the simulator failed stepping from t = "
                         f"{sim.get_context().get_time():.3f} s: {e}") from e


def _crossed(g0: float, g1: float, direction: int) -> bool:
    if direction > 0:
        return g0 < 0 <= g1
    if direction < 0:
        return g0 > 0 >= g1
    return (g0 < 0 <= g1) or (g0 > 0 >= g1)


class ReturnMap:
    """x → (x at the `crossing`-th crossing of the section, time taken); see the module doc."""

    def __init__(self, system, guard: Callable, embed: Callable, project: Callable, *,
                 direction: int = 1, context=None, step: float = 0.01,
                 time_tolerance: float = 1e-12, max_time: float = 10.0,
                 max_seconds: float | None = None, abort: Callable | None = None,
                 crossing: int = 1, accuracy: float | None = 1e-12,
                 simulator: Callable | None = None):
        if direction not in (-1, 0, 1):
            raise ValueError(f"direction must be -1, 0 or +1, got {direction!r}")
        if not (step > 0 and max_time > 0 and time_tolerance > 0):
            raise ValueError("step, max_time and time_tolerance must be positive")
        if not (isinstance(crossing, int) and crossing >= 1):
            raise ValueError(f"crossing must be a whole number >= 1, got {crossing!r}")
        self.system, self.guard, self.embed, self.project = system, guard, embed, project
        self.direction, self.step, self.time_tolerance = direction, step, time_tolerance
        self.max_time, self.max_seconds, self.abort, self.crossing = \
            max_time, max_seconds, abort, crossing
        self.context = context if context is not None else system.CreateDefaultContext()
        self.continuous = self.context.num_continuous_states() > 0
        if self.continuous and accuracy is not None:
            self.context.SetAccuracy(accuracy)
        self.default = self.context.Clone()
        self.scratch = self.context.Clone()
        # simulator(context): what steps the system (a FerlDiagram's, with its unit quaternion)
        make = simulator if simulator is not None else (lambda ctx: Simulator(system, ctx))
        self.sim = make(self.context)
        self.scratch_sim = make(self.scratch)
        if self.continuous and accuracy is not None:
            for sim in (self.sim, self.scratch_sim):
                sim.get_mutable_integrator().set_target_accuracy(accuracy)
        self.evaluations = 0

    def __call__(self, x) -> tuple[np.ndarray, float]:
        self.evaluations += 1
        wall0 = time.perf_counter()
        self.context.SetTimeStateAndParametersFrom(self.default)
        self.embed(np.asarray(x, dtype=float), self.context)
        self.sim.Initialize()
        t0 = self.context.get_time()
        g_prev, found = float(self.guard(self.context)), 0
        steps = int(math.ceil(self.max_time / self.step))
        for k in range(1, steps + 1):
            if self.max_seconds is not None and time.perf_counter() - wall0 > self.max_seconds:
                raise BudgetExhausted(
                    f"no crossing within the wall-clock budget of {self.max_seconds} s "
                    f"(simulated {self.context.get_time() - t0:.3f} s)")
            before = self.context.Clone() if self.continuous else None
            _advance(self.sim, t0 + k * self.step)
            g = float(self.guard(self.context))
            if self.abort is not None and (why := self.abort(self.context)):
                raise NoCrossing(why)
            if _crossed(g_prev, g, self.direction):
                found += 1
                if found == self.crossing:
                    if self.continuous:
                        self._localize(before, g_prev)
                    return np.asarray(self.project(self.context), dtype=float), \
                        self.context.get_time() - t0
            g_prev = g
        raise NoCrossing(f"no crossing of the section within {self.max_time} s of simulated "
                         f"time" + (f" ({found} of {self.crossing} found)" if found else ""))

    def _localize(self, before, g_before: float) -> None:
        """Bisection on time between `before` and the crossed state now in self.context;
        leaves self.context at the end of the final bracket with pending resets applied."""
        t_lo, t_hi = before.get_time(), self.context.get_time()
        lo = before
        while t_hi - t_lo > self.time_tolerance:
            t_mid = 0.5 * (t_lo + t_hi)
            if t_mid in (t_lo, t_hi):  # floating-point resolution reached
                break
            self.scratch.SetTimeStateAndParametersFrom(lo)
            self.scratch_sim.Initialize()
            _advance(self.scratch_sim, t_mid)
            self.scratch_sim.AdvancePendingEvents()
            if _crossed(g_before, float(self.guard(self.scratch)), self.direction):
                t_hi = t_mid
                self.context.SetTimeStateAndParametersFrom(self.scratch)
            else:
                t_lo, lo = t_mid, self.scratch.Clone()
        self.sim.Initialize()
        self.sim.AdvancePendingEvents()
