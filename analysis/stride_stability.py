"""Stride-to-stride stability and periodic orbits of every shipped policy → docs/gait.md.

    python analysis/stride_stability.py [--seconds 60] [--orbit-seconds 40]

Each policy runs 60 s (~100 strides) in the Drake diagram from the nominal crouch (if it falls
first, from noisy starts, seeds 1–8, keeping the longest). `stride_stability` (gait/stride.py)
gives the stride-to-stride max |λ| at four phases of the left stride with its bootstrap
interval and the shuffled-order baseline, the stride-time CV and the divergence exponent;
`periodic_orbits_of` (gait/report.py) searches period-1..4 orbits of the closed loop by
multiple shooting from the recorded section states (a wall-clock budget per period). Writes
the table between the markers of docs/gait.md, docs/figures/stride_stability.png and .json.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
POLICIES = sorted(p.stem for p in (ROOT / "models" / "policies").glob("*.pt"))


def _orbit_cell(found, residual, max_multiplier, reason) -> str:
    if found:
        return f"**found** (\\|λ\\| {max_multiplier:.2f})"
    if np.isfinite(residual):
        return f"{residual:.2f}"
    return "budget out" if "budget" in reason else "fell"


def _case(path) -> str:
    from ferl_drake.control.policy import PolicyFile

    return PolicyFile.load(path).default_case


def long_rollout(name: str, seconds: float):
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.diagram import build_diagram
    from ferl_drake.gait.record import record_longest

    pf = PolicyFile.load(ROOT / "models" / "policies" / f"{name}.pt")
    return record_longest(build_diagram(pf.default_case, feedback=pf), seconds)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--orbit-seconds", type=float, default=40.0,
                    help="wall-clock budget of each periodic-orbit search")
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.diagram import build_diagram
    from ferl_drake.figures import plt, save_figure, write_doc_blocks
    from ferl_drake.gait.report import periodic_orbits_of
    from ferl_drake.gait.stride import stride_stability

    results, rows = {}, []
    cols = min(len(POLICIES), 6)
    nrows = -(-len(POLICIES) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(2.6 * cols, 2.9 * nrows), squeeze=False)
    axes = axes.ravel()
    for ax in axes[len(POLICIES):]:
        ax.axis("off")
    for ax, name in zip(axes, POLICIES):
        r, start = long_rollout(name, args.seconds)
        s = stride_stability(r)
        s["rollout_seconds"] = float(r.fell_at if r.fell else r.t[-1])
        s["start"] = start
        pf_path = ROOT / "models" / "policies" / f"{name}.pt"
        orbits = periodic_orbits_of(build_diagram(_case(pf_path), feedback=pf_path), r,
                                    max_seconds=args.orbit_seconds)
        s["periodic_orbits"] = [o.to_dict() for o in orbits]
        results[name] = s
        th = np.linspace(0, 2 * np.pi, 200)
        ax.plot(np.cos(th), np.sin(th), "k-", lw=0.8)
        cells = []
        for phase, p in s["phases"].items():
            if "max_multiplier" not in p:
                cells.append("too few strides")
                continue
            z = np.array([complex(a, b) for a, b in p["multipliers"]])
            ax.plot(z.real, z.imag, "o", ms=3, label=f"φ {phase}")
            lo, hi = p["interval"]
            cells.append(f"{p['max_multiplier']:.2f} ({lo:.2f}–{hi:.2f}; shuffled "
                         f"{p['baseline']:.2f}, halves {p['halves'][0]:.2f}/"
                         f"{p['halves'][1]:.2f})")
        if s["phases"].get("0.00", {}).get("baseline"):
            ax.add_patch(plt.Circle((0, 0), s["phases"]["0.00"]["baseline"], color="0.85",
                                    zorder=0))
        ax.set_aspect("equal")
        ax.set_xlim(-1.3, 1.3)
        ax.set_ylim(-1.3, 1.3)
        ax.set_title(f"{name}\n{s['strides']} strides", fontsize=8)
        ax.tick_params(labelsize=6)
        orbit_cell = ", ".join(
            f"k={o.k}: " + _orbit_cell(o.found, o.residual, o.max_multiplier, o.reason)
            for o in orbits)
        rows.append(f"| {name} | {s['rollout_seconds']:.0f} s ({start}), {s['strides']} | "
                    + " | ".join(cells) + f" | {s['stride_time_cv']:.3f} | "
                    f"{s['divergence_exponent']:.2f} | {orbit_cell} |")
        print(rows[-1], flush=True)
    axes[0].legend(fontsize=6, loc="lower left")
    fig.suptitle("stride-to-stride multipliers at four phases of the left stride (grey: the "
                 "shuffled-order baseline's mean |λ| at φ 0)", fontsize=8)
    save_figure(fig, ROOT / "docs" / "figures" / "stride_stability.png", dpi=110)
    table = "\n".join(["| policy | rollout, strides | max \\|λ\\| at φ 0 (95 % CI; baseline; "
                       "halves) | φ 0.25 | φ 0.5 | φ 0.75 | stride-time CV | divergence "
                       "exponent (1/stride) | periodic orbit k = 1–4: found, or the "
                       "relative residual Newton stalled at |",
                       "|---|---|---|---|---|---|---|---|---|"] + rows)
    write_doc_blocks(ROOT / "docs" / "gait.md", {"stride-stability": table})
    atomic.write_json(ROOT / "docs" / "figures" / "stride_stability.json", results)
    print(table)


if __name__ == "__main__":
    main()
