"""A learned gait as a dynamical system: periodic orbit or chaos, with the stride-to-stride view.

``gait_dynamics(fd, rollout)`` answers, for one closed loop and a recording of it, the question
Underactuated Robotics asks of a walker:

- **periodic orbits** of the stride map (FerlReturnMap, exact on the recorded loop) of period
  k = 1..8 by piece-aware multiple shooting from the recording's best k-recurrence: an orbit
  (residual ≤ 1e-8, its tick counts, period in ticks and seconds, minimal period, multipliers)
  or, per k, the residual floor Newton reached and why it stopped;
- the **largest Lyapunov exponent** of the stride map along the recording with its interval
  (positive with the interval above 0: nearby strides separate, the gait is chaotic);
- the **stride-to-stride estimate** (gait/stride.py: regression multipliers with a bootstrap
  interval) and the stride-time CV, the start from rest left out;
- a **verdict**: "periodic orbit" (found; "unstable" where its largest multiplier exceeds 1,
  with "the strides wander chaotically near it" where λ1 > 0 too; "consistent with the
  strides" where that multiplier lies inside the stride estimate's interval), "chaotic" (no
  orbit, λ1 > 0 with its interval), or "no orbit" (neither shown).
"""

from __future__ import annotations

import numpy as np

from ferl_drake.gait.limit_cycle import FerlReturnMap
from ferl_drake.gait.orbits import largest_lyapunov, search_orbits
from ferl_drake.gait.return_map import BudgetExhausted, NoCrossing
from ferl_drake.gait.stride import START_FROM_REST, stride_stability

ORBIT_TOL = 1e-8
ORBIT_EVALUATIONS = 800  # map evaluations each period's search may spend (the gait table's)
NEWTON_STEPS = 12  # accepted Newton steps each period's search may take
ANALYZE_ORBIT_EVALUATIONS = 400  # `ferl analyze`'s quicker search (periods 1–4)


def gait_dynamics(fd, rollout, *, ks=tuple(range(1, 9)),
                  orbit_evaluations: int = ORBIT_EVALUATIONS, newton_steps: int = NEWTON_STEPS,
                  lyapunov_block: int | None = None,
                  after: float = START_FROM_REST) -> dict:
    """Orbits, Lyapunov exponent and the stride-to-stride estimate of one recorded gait (see
    the module doc), as JSON-ready values.

    :param fd: the FerlDiagram the rollout was recorded in
    :param rollout: its Rollout (from ``record``), the longer the better (≥ 200 strides)
    :param ks: the orbit periods to search (strides)
    :param orbit_evaluations: map evaluations each period's search may spend (a count, not
        seconds, so the table does not depend on the machine's load; a fresh Jacobian of a
        period-k search costs 2nk of them, a Broyden step k)
    :param newton_steps: accepted Newton steps each period's search may take
    :param after: seconds of the start from rest left out
    :param lyapunov_block: strides per batch of the exponent's interval (None: 10, fewer for
        short recordings, at least 3)
    """
    P = FerlReturnMap(fd)
    out = {"rollout_seconds": float(rollout.fell_at if rollout.fell else rollout.t[-1]),
           "fell": bool(rollout.fell)}
    try:
        states, _ = P.section_states_from_record(rollout, after=after)
    except NoCrossing as e:
        return {**out, "sections": 0, "verdict": "no sections", "reason": str(e)}
    out["sections"] = int(len(states))
    orbits = search_orbits(P, states, ks, newton_steps=newton_steps, tol=ORBIT_TOL,
                           max_evaluations=orbit_evaluations)
    out["orbits"] = [o.to_dict() for o in orbits]
    out["orbit"] = orbit_summary(orbits)
    out["residual_floor"] = {str(o.k): o.residual for o in orbits}
    out["lyapunov"] = lyapunov_summary(P, states, lyapunov_block)
    s = stride_stability(rollout, phases=(0.0,), skip=after)
    phase0 = s["phases"].get("0.00", {})
    out["stride_estimate"] = {k: phase0[k] for k in ("max_multiplier", "interval", "baseline",
                                                     "above_baseline", "bootstrap")
                              if k in phase0} \
        or {"error": phase0.get("error", "no strides")}
    out["strides"] = s["strides"]
    out["stride_time_cv"] = s["stride_time_cv"]
    out["verdict"] = gait_verdict(out)
    return out


def orbit_summary(orbits) -> dict | None:
    """The found orbit of shortest minimal period, JSON-ready (its period in seconds and ticks,
    pieces, residual, multipliers), or None: the orbit cell of both robots' tables."""
    found = [o for o in orbits if o.found]
    if not found:
        return None
    best = min(found, key=lambda o: o.minimal_period)
    ticks = sum(sum(p) for p in best.pieces[:best.minimal_period]) if best.pieces else None
    return {"k": best.k, "minimal_period": best.minimal_period,
            "period_s": best.period * best.minimal_period / best.k,
            "period_ticks": ticks, "pieces": [list(p) for p in best.pieces or ()],
            "residual": best.residual, "max_multiplier": best.max_multiplier,
            "multipliers_abs": sorted(np.abs(best.multipliers).tolist(), reverse=True)[:6]}


def lyapunov_summary(P, states, block: int | None = None, **kw) -> dict:
    """The largest Lyapunov exponent along the recorded sections (blocks of ≤ 10 strides,
    a quarter of the record where shorter; `kw` to largest_lyapunov, e.g. d0), or the reason
    there is none."""
    try:
        block = block or max(3, min(10, (len(states) - 1) // 4))
        return largest_lyapunov(P, states, block=block, **kw).to_dict()
    except ValueError as e:
        return {"error": str(e)}
    except (NoCrossing, BudgetExhausted) as e:  # a recorded section the map cannot follow
        return {"error": f"{type(e).__name__}: {e}"}


def gait_verdict(d: dict) -> str:
    """The verdict from a gait's figures: a periodic orbit (unstable, with chaos near it, and
    whether the strides agree), chaos (the exponent's interval above zero), or no orbit."""
    lam = d.get("lyapunov", {})
    chaotic = "interval" in lam and lam["interval"][0] > 0
    if d["orbit"] is not None:
        unstable = d["orbit"]["max_multiplier"] > 1
        notes = ["unstable" + ("; the strides wander chaotically near it" if chaotic else "")] \
            if unstable else []
        est = d["stride_estimate"]
        if "interval" in est:
            lo, hi = est["interval"]
            notes.append("consistent with the strides" if lo <= d["orbit"]["max_multiplier"]
                         <= hi else "outside the stride estimate's interval")
        return "periodic orbit" + (f" ({'; '.join(notes)})" if notes else "")
    if chaotic:
        return "chaotic"
    return "no orbit"
