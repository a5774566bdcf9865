"""Periodic orbit or chaos for every shipped quadruped gait → docs/gait.md and docs/results.md.

    python analysis/quadruped_dynamics.py [--only GLOB]

Each current quadruped policy of the manifest, and the feedforward alone (zero feedback, the
peer of analysis/quadruped.py), runs 60 s in its closed-loop Drake diagram from the spec's
stance (gait/robot_dynamics.py: `record_robot`, seed 0). `dynamics_of` then searches periodic
orbits of period 1–4 feedforward cycles on the return map of the whole loop (section: the
feedforward entering its first state), computes the largest Lyapunov exponent of that map
along the recording and the stride-to-stride estimate, the start from rest (2.5 s) left out —
the same questions and budgets as docs/gait.md's Ranger Max table (each period's search has a
budget of map evaluations, not seconds; the Newton steps a search may take are more,
NEWTON_STEPS below). Results are cached per policy in
docs/figures/quadruped_dynamics.json with their settings (a row computed otherwise, or one
`--only` matches, is re-run); the gait diagram of each recording goes to
docs/figures/quadruped/<policy>_gait_diagram.png; block ``quadruped-dynamics``.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "quadruped_dynamics.json"
FIGURES = ROOT / "docs" / "figures" / "quadruped"
DOCS = (ROOT / "docs" / "gait.md", ROOT / "docs" / "results.md")
SECONDS = 60.0
KS = (1, 2, 3, 4)
# Newton steps a period's search may take: more than the Ranger Max table's 12, which cut the
# FERL varied trot's period-1 search at 5.6e-8 while its residual still fell (it converges to
# 3e-15 in a few more); the map-evaluation budget, what a search costs, stays the table's.
NEWTON_STEPS = 30


def settings() -> dict:
    """What a cached row was computed with (a row computed otherwise is re-run)."""
    from ferl_drake.gait.dynamics import ORBIT_EVALUATIONS

    return {"seconds": SECONDS, "orbit_evaluations": ORBIT_EVALUATIONS,
            "newton_steps": NEWTON_STEPS, "ks": list(KS), "checks": "d0 1e-6, piece jacobian"}


def diagram_path(name: str) -> Path:
    slug = "feedforward_alone" if name.startswith("feedforward alone") else name
    return FIGURES / f"{slug}_gait_diagram.png"


def measure(name: str, policy) -> dict:
    """One policy's dynamics (dynamics_of's JSON-ready figures) and its gait diagram."""
    from ferl_drake.gait.robot_dynamics import (
        closed_loop,
        dynamics_of,
        plot_footfalls,
        record_robot,
    )

    s = settings()
    rd = closed_loop(policy)
    r = record_robot(rd, SECONDS)
    d = dynamics_of(rd, r, ks=KS, orbit_evaluations=s["orbit_evaluations"],
                    newton_steps=s["newton_steps"])
    if d.get("sections"):
        d.update(checks(rd, r))
    FIGURES.mkdir(parents=True, exist_ok=True)
    plot_footfalls(r, rd.spec.feet, diagram_path(name), f"{name}: {d['gait']}")
    d["settings"] = s
    return d


def checks(rd, r) -> dict:
    """Two checks on the exponent: the same exponent from perturbations 100 × larger (a map's
    derivative does not depend on the step, solver noise would shrink as 1/d0), and the
    largest |eigenvalues| of the map's finite-difference Jacobian at the last recorded section
    (what the strides see locally: > 1 an unstable direction, ≈ 1 a neutral one)."""
    from ferl_drake.gait.dynamics import lyapunov_summary
    from ferl_drake.gait.orbits import piece_jacobian
    from ferl_drake.gait.return_map import NoCrossing, PieceChanged
    from ferl_drake.gait.robot_dynamics import START_FROM_REST, RobotReturnMap

    P = RobotReturnMap(rd)
    states, _ = P.section_states_from_record(r, after=START_FROM_REST)
    out = {"lyapunov_d0_1e-6": lyapunov_summary(P, states, d0=1e-6)}
    try:  # central differences inside the section's tick piece, as the orbit search takes them
        J = piece_jacobian(P, states[-1], 1e-6)
        out["jacobian_at_record"] = sorted(np.abs(np.linalg.eigvals(J)).tolist(),
                                           reverse=True)[:3]
    except (PieceChanged, NoCrossing) as e:  # a boundary within 1e-10, or a failed step
        out["jacobian_at_record"] = {"error": str(e)}
    return out


def row(name: str, d: dict) -> str:
    from gait_dynamics import orbit_cell, residual_floors  # the Ranger Max table's cells

    if d.get("verdict") == "no sections":
        return f"| {name} | {d['gait']} | — | no sections: {d['reason']} | | | | | |"
    orbit, floors = orbit_cell(d["orbit"]), residual_floors(d)
    lam = d["lyapunov"]
    lyap = (f"{lam['per_second']:+.2f} ({lam['interval'][0]:+.2f} to "
            f"{lam['interval'][1]:+.2f})" if "interval" in lam else lam.get("error", "—"))
    est = d["stride_estimate"]
    stride = (f"{est['max_multiplier']:.2f} ({est['interval'][0]:.2f}–{est['interval'][1]:.2f};"
              f" shuffled {est['baseline']:.2f})" if "interval" in est else
              est.get("error", "—").split(" (")[0])
    length = f"{d['rollout_seconds']:.0f} s{', fell' if d['fell'] else ''}, {d['sections']}"
    big = d.get("lyapunov_d0_1e-6", {})
    lyap += f"; d0 1e-6: {big['per_second']:+.2f}" if "per_second" in big else ""
    jac = d.get("jacobian_at_record", [])
    eigs = (" / ".join(f"{e:.2f}" for e in jac) or "—") if isinstance(jac, list) else \
        "— (" + jac["error"].split(" (")[0] + ")"
    return (f"| {name} | {d['gait']} | {length} | **{d['verdict']}** | {orbit} | {floors} | "
            f"{lyap} | {eigs} | {stride} |")


def table(results: dict) -> str:
    """The block: one row per recorded gait, the feedforward alone first."""
    names = sorted(results, key=lambda n: (not n.startswith("feedforward alone"), n))
    return "\n".join(
        ["| policy | gait | rollout, sections | verdict | periodic orbit | residual floor per "
         "period k | largest Lyapunov exponent 1/s (95 % CI; from 100 × larger perturbations) "
         "| largest \\|eigenvalues\\| of the map's Jacobian at the last section | "
         "stride-to-stride max \\|λ\\| (95 % CI; shuffled baseline) |",
         "|---|---|---|---|---|---|---|---|---|"]
        + [row(n, results[n]) for n in names]
        + ["", "A section is the feedforward entering its first state, once per feedforward "
           "cycle. Residual floor: the relative residual a period's search ended at, marked by "
           "why it ended: s, no step lowers it (stalled); p, a step leaves the strides' tick "
           "piece; b, its budget of map evaluations ran out; n, the map had no crossing; "
           "unmarked, an orbit below 1e-8. The exponent's perturbation is 1e-8 (d0); a "
           "derivative gives the same exponent from 1e-6, solver noise a smaller one."])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="glob of policy names to re-run; default: those not cached "
                                   "with the current settings")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).parent))
    from quadruped import PEER, policies, zero_policy

    from ferl_drake import atomic
    from ferl_drake.figures import write_doc_blocks
    from ferl_drake.resources import shipped_policy

    cached = json.loads(CACHE.read_text()) if CACHE.is_file() else {}
    wanted = [PEER, *policies()]
    results = {n: cached[n] for n in wanted
               if n in cached and cached[n].get("settings") == settings()}
    for name in wanted:
        if (fnmatch.fnmatch(name, args.only) if args.only else name not in results):
            policy = zero_policy() if name == PEER else shipped_policy(name)
            results[name] = measure(name, policy)
            atomic.write_text(CACHE, json.dumps(results, indent=1, default=float) + "\n")
            print(row(name, results[name]), flush=True)
    for doc in DOCS:
        write_doc_blocks(doc, {"quadruped-dynamics": table(results)})
    print(f"wrote {CACHE} and block quadruped-dynamics in {', '.join(d.name for d in DOCS)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
