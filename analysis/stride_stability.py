"""Stride-to-stride stability and periodic orbits of every shipped policy → docs/gait.md.

    python analysis/stride_stability.py [--seconds 30] [--orbit-evaluations 400] [--only GLOB]

Each policy runs 30 s (50–250 strides) in the Drake diagram from the nominal crouch (if it falls
first, from noisy starts, seeds 1–8, keeping the longest). `stride_stability` (gait/stride.py)
gives the stride-to-stride max |λ| at four phases of the left stride with its bootstrap
interval and the shuffled-order baseline, the stride-time CV and the divergence exponent;
`periodic_orbits_of` (gait/report.py) searches period-1..4 orbits of the closed loop by
multiple shooting from the recorded section states (a budget of map evaluations per period,
`--orbit-evaluations`). Results are cached per policy in docs/figures/stride_stability.json:
by default only policies missing from it are run, `--only` re-runs the matching ones. Writes
the table between the markers of docs/gait.md and docs/figures/stride_stability.png from the
whole cache.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
POLICIES = sorted(p.stem for p in (ROOT / "models" / "policies").glob("*.pt"))
CACHE = ROOT / "docs" / "figures" / "stride_stability.json"


def _orbit_cell(o: dict) -> str:
    if o["found"]:
        return f"**found** (\\|λ\\| {o['max_multiplier']:.2f})"
    if np.isfinite(o["residual"]):
        return f"{o['residual']:.2f}"
    return "budget out" if "budget" in o["reason"] else "fell"


def measure(name: str, seconds: float, orbit_evaluations: int) -> dict:
    """One policy's stride-to-stride numbers and orbit searches, as JSON-ready values."""
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.diagram import build_diagram
    from ferl_drake.gait.record import record_longest
    from ferl_drake.gait.report import periodic_orbits_of
    from ferl_drake.gait.stride import stride_stability

    path = ROOT / "models" / "policies" / f"{name}.pt"
    case = PolicyFile.load(path).default_case
    r, start = record_longest(build_diagram(case, feedback=path), seconds)
    s = stride_stability(r)
    s["rollout_seconds"] = float(r.fell_at if r.fell else r.t[-1])
    s["start"] = start
    orbits = periodic_orbits_of(build_diagram(case, feedback=path), r,
                                max_evaluations=orbit_evaluations)
    s["periodic_orbits"] = [o.to_dict() for o in orbits]
    s["settings"] = {"seconds": seconds, "orbit_evaluations": orbit_evaluations}
    return s


def current(s: dict) -> bool:
    """A cached row made the current way — intervals from the residual bootstrap (older rows
    resampled stride pairs, which inflates max |λ|: gait/stride.py), orbit searches with a
    budget of map evaluations (older ones: of seconds) — others are re-run."""
    from ferl_drake.gait.stride import older_bootstrap

    return "orbit_evaluations" in s.get("settings", {}) and not any(
        older_bootstrap(p) for p in s["phases"].values() if "interval" in p)


def table_row(name: str, s: dict) -> str:
    from ferl_drake.gait.stride import older_bootstrap

    cells = []
    for p in s["phases"].values():
        if "max_multiplier" not in p:
            cells.append("too few strides")
            continue
        lo, hi = p["interval"]
        old = ", pairs bootstrap" if older_bootstrap(p) else ""
        cells.append(f"{p['max_multiplier']:.2f} ({lo:.2f}–{hi:.2f}{old}; shuffled "
                     f"{p['baseline']:.2f}, halves {p['halves'][0]:.2f}/{p['halves'][1]:.2f})")
    orbits = ", ".join(f"k={o['k']}: {_orbit_cell(o)}" for o in s["periodic_orbits"])
    return (f"| {name} | {s['rollout_seconds']:.0f} s ({s['start']}), {s['strides']} | "
            + " | ".join(cells) + f" | {s['stride_time_cv']:.3f} | "
            f"{s['divergence_exponent']:.2f} | {orbits} |")


def figure(results: dict, path: Path):
    from ferl_drake.figures import plt, save_figure

    names = list(results)
    cols = min(len(names), 6)
    nrows = -(-len(names) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(2.6 * cols, 2.9 * nrows), squeeze=False)
    axes = axes.ravel()
    for ax in axes[len(names):]:
        ax.axis("off")
    th = np.linspace(0, 2 * np.pi, 200)
    for ax, name in zip(axes, names):
        s = results[name]
        ax.plot(np.cos(th), np.sin(th), "k-", lw=0.8)
        for phase, p in s["phases"].items():
            if "multipliers" in p:
                z = np.array([complex(a, b) for a, b in p["multipliers"]])
                ax.plot(z.real, z.imag, "o", ms=3, label=f"φ {phase}")
        if s["phases"].get("0.00", {}).get("baseline"):
            ax.add_patch(plt.Circle((0, 0), s["phases"]["0.00"]["baseline"], color="0.85",
                                    zorder=0))
        ax.set_aspect("equal")
        ax.set_xlim(-1.3, 1.3)
        ax.set_ylim(-1.3, 1.3)
        ax.set_title(f"{name}\n{s['strides']} strides", fontsize=8)
        ax.tick_params(labelsize=6)
    axes[0].legend(fontsize=6, loc="lower left")
    fig.suptitle("stride-to-stride multipliers at four phases of the left stride (grey: the "
                 "shuffled-order baseline's mean |λ| at φ 0)", fontsize=8)
    save_figure(fig, path, dpi=110)


def block(results: dict) -> str:
    """docs/gait.md's stride-stability block from the cached results (name → measure())."""
    return "\n".join(["| policy | rollout, strides | max \\|λ\\| at φ 0 (95 % CI; baseline; "
                      "halves) | φ 0.25 | φ 0.5 | φ 0.75 | stride-time CV | divergence "
                      "exponent (1/stride) | periodic orbit k = 1–4: found, or the "
                      "relative residual Newton stalled at |",
                      "|---|---|---|---|---|---|---|---|---|"]
                     + [table_row(n, s) for n, s in sorted(results.items())])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--orbit-evaluations", type=int, default=400,
                    help="map evaluations each periodic-orbit search may spend")
    ap.add_argument("--only", default=None,
                    help="glob of policy names to (re)run; default: those not in the cache")
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.figures import cached_results, write_doc_blocks

    results, todo = cached_results(CACHE, POLICIES, only=args.only, valid=current)
    print(f"{len(todo)} policies to run, {len(results) - sum(n in results for n in todo)} "
          "cached", flush=True)
    for name in todo:
        results[name] = json.loads(json.dumps(measure(name, args.seconds, args.orbit_evaluations)))
        atomic.write_json(CACHE, dict(sorted(results.items())))  # a kill loses one policy
        print(table_row(name, results[name]), flush=True)
    results = dict(sorted(results.items()))
    figure(results, ROOT / "docs" / "figures" / "stride_stability.png")
    table = block(results)
    write_doc_blocks(ROOT / "docs" / "gait.md", {"stride-stability": table})
    atomic.write_json(CACHE, results)
    print(table)


if __name__ == "__main__":
    main()
