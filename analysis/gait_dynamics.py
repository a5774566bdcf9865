"""Periodic orbit or chaos for every shipped walking or running gait → docs/gait.md.

    python analysis/gait_dynamics.py [--seconds 210] [--orbit-evaluations N] [--only GLOB]

Each shipped policy (the manifest's current ones) whose main gait in the mended
evaluation (docs/figures/evaluation.json) is walk or run runs up to `--seconds` in the Drake
diagram (the unit-quaternion physics) from the nominal crouch — if it falls first, from noisy
starts (seeds 1–8), keeping the longest: ≥ 200 strides where the gait lasts that long, the
longest available otherwise (the table says how many). `gait_dynamics` (gait/dynamics.py) then
searches periodic orbits of period 1–8 strides, computes the largest Lyapunov exponent of the
stride map along the recording, and the stride-to-stride estimate, the start from rest (2.5 s)
left out. Each period's search has a budget of map evaluations (not seconds: the table must not
depend on the machine's load). Results are cached per policy in docs/figures/gait_dynamics.json
with their settings (`--only` re-runs the matching ones, as does a change of settings); the
table between the markers of docs/gait.md and docs/figures/gait_dynamics.png are written from
the whole cache.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "gait_dynamics.json"
EVALUATION = ROOT / "docs" / "figures" / "evaluation.json"
GAITS = ("walk", "run")


def human_cv(gait: str) -> str:
    """The human stride-time CV range of a gait from models/human_gait_references.json."""
    refs = json.loads((ROOT / "models" / "human_gait_references.json").read_text())
    r = refs.get(gait, {}).get("stride_time_cv")
    return f"human {r['range'][0]:g}–{r['range'][1]:g}" if r else "no human reference kept"


def gaits_to_analyse() -> dict[str, str]:
    """Policy name -> its main gait, for every shipped (the manifest's current) walker and
    runner: the cases' current settings, the ablation's and the robust candidates' alike; and
    the robust runner candidates' 8 M policies whatever their class (trained as runners, they
    belong to chaos-and-falls' runners: G's skips by its toe stubs, docs/evaluation.md)."""
    from ferl_drake.manifest import current
    from ferl_drake.resources import checkout_script

    robust = checkout_script("analysis/robust.py")
    runners = {n for c in robust.CANDIDATES for n in robust.candidate_names(c)}
    shipped = {e.name for e in current()}
    ev = json.loads(EVALUATION.read_text())
    out = {}
    for key, e in sorted(ev.items()):
        name, variant = key.split("|")
        if variant != "nominal" or name not in shipped:
            continue
        if not e.get("plant", {}).get("unit_quaternion"):
            continue
        gait = max(e["gait_share"], key=e["gait_share"].get)
        if gait in GAITS or name in runners:
            out[name] = gait
    return out


def measure(name: str, seconds: float, orbit_evaluations: int) -> dict:
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.diagram import build_diagram
    from ferl_drake.gait.dynamics import gait_dynamics
    from ferl_drake.gait.record import record_longest
    from ferl_drake.resources import shipped_policy

    pf = PolicyFile.load(shipped_policy(name))
    fd = build_diagram(pf.default_case, feedback=pf)
    r, start = record_longest(fd, seconds)
    d = gait_dynamics(fd, r, orbit_evaluations=orbit_evaluations)
    d["start"] = start
    d["settings"] = settings(seconds, orbit_evaluations)
    return d


def settings(seconds: float, orbit_evaluations: int) -> dict:
    """What a cached row was computed with (a row computed otherwise is re-run)."""
    from ferl_drake.gait import dynamics

    sig = dynamics.gait_dynamics.__kwdefaults__
    return {"seconds": seconds, "orbit_evaluations": orbit_evaluations,
            "newton_steps": sig["newton_steps"], "ks": list(sig["ks"])}


OUTCOME = {"Stalled": "s", "PieceChanged": "p", "BudgetExhausted": "b", "NoCrossing": "n"}


def _lyap(d: dict) -> str:
    lam = d.get("lyapunov", {})
    if "interval" not in lam:
        return lam.get("error", "—")
    lo, hi = lam["interval"]
    return f"{lam['per_second']:+.2f} ({lo:+.2f} to {hi:+.2f}); {lam['per_stride']:+.2f}/stride"


def orbit_cell(o: dict | None) -> str:
    """The orbit found (its period in ticks where the map counts them), or none."""
    if o is None:
        return "none"
    ticks = f"{o['period_ticks']} ticks, " if "period_ticks" in o else ""
    return (f"period {o['minimal_period']} ({ticks}{o['period_s']:.2f} s), residual "
            f"{o['residual']:.1e}, max \\|λ\\| {o['max_multiplier']:.3f}")


def residual_floors(d: dict) -> str:
    """Each period's residual floor, marked by why its search ended (OUTCOME's letters)."""
    why = {str(o["k"]): OUTCOME.get(o.get("outcome"), "") for o in d["orbits"]
           if not o["found"]}
    return ", ".join(f"{k}: {v:.2g}{why.get(k, '')}" if np.isfinite(v) else f"{k}: fell"
                     for k, v in d["residual_floor"].items())


def table_row(name: str, gait: str, d: dict) -> str:
    if d.get("verdict") == "no sections":
        return f"| {name} | {gait} | — | no sections: {d['reason']} | | | | | |"
    orbit, floors = orbit_cell(d["orbit"]), residual_floors(d)
    est = d["stride_estimate"]
    from ferl_drake.gait.stride import older_bootstrap

    pairs = ", pairs bootstrap" if older_bootstrap(est) else ""
    stride = f"{est['max_multiplier']:.2f} ({est['interval'][0]:.2f}–" \
             f"{est['interval'][1]:.2f}{pairs})" if "interval" in est else \
        est.get("error", "—").split(" (")[0]  # the reason, without its aside
    length = f"{d['rollout_seconds']:.0f} s ({d['start']}{', fell' if d['fell'] else ''}), " \
             f"{d['strides']} strides" + ("" if d["strides"] >= 200 else " (< 200: all it has)")
    return (f"| {name} | {gait} | {length} | **{d['verdict']}** | {orbit} | {floors} | "
            f"{_lyap(d)} | {stride} | {d['stride_time_cv']:.3f} ({human_cv(gait)}) |")


def table(results: dict, gaits: dict) -> str:
    """docs/gait.md's block: one row per analysed gait."""
    return "\n".join(
        ["| policy | gait | rollout, strides | verdict | periodic orbit | residual floor per "
         "period k | largest Lyapunov exponent 1/s (95 % CI) | stride-to-stride max \\|λ\\| "
         "(95 % CI) | stride-time CV |", "|---|---|---|---|---|---|---|---|---|"]
        + [table_row(n, gaits.get(n, "?"), d) for n, d in sorted(results.items())]
        + ["", "Residual floor: the relative residual a period's search ended at, marked by why "
           "it ended: s, no step lowers it with a fresh Jacobian (stalled); p, every shortened "
           "step leaves the strides' tick piece; b, its budget of map evaluations ran out "
           "(Newton steps or evaluations, see the orbit's reason in the JSON); unmarked, an "
           "orbit below 1e-8."])


def fall_measurements() -> dict[str, dict]:
    """Policy name -> its measurement over seed blocks of 10-s episodes from rest (a dict with
    "blocks"), from the robust screening's cache, else fall_blocks': each read once."""
    from ferl_drake.resources import checkout_script

    out: dict[str, dict] = {}
    for script in ("fall_blocks", "robust"):  # the robust screening's measurement wins
        cache = checkout_script(f"analysis/{script}.py").CACHE
        for name, m in (json.loads(cache.read_text()) if cache.is_file() else {}).items():
            if m.get("blocks"):
                out[name] = m
    return out


def _ranks(x) -> np.ndarray:
    """Ranks 1..n, ties given their average rank."""
    x = np.asarray(x, float)
    order = np.argsort(x, kind="stable")
    r = np.empty(len(x))
    r[order] = np.arange(1, len(x) + 1)
    for v in np.unique(x):
        r[x == v] = r[x == v].mean()
    return r


def _centred_ranks(x, y) -> tuple[np.ndarray, np.ndarray, float]:
    """x's and y's ranks less their means, and the norm their correlation divides by."""
    rx, ry = _ranks(x), _ranks(y)
    rx, ry = rx - rx.mean(), ry - ry.mean()
    return rx, ry, float(np.sqrt((rx @ rx) * (ry @ ry)))


def spearman_exact(x, y) -> tuple[float, float]:
    """Spearman's ρ of x and y and its exact two-sided permutation p-value (every ordering of
    y; n ≤ 8 keeps that at most 40,320)."""
    import itertools

    rx, ry, norm = _centred_ranks(x, y)
    if not 3 <= len(rx) <= 8:
        raise ValueError(f"spearman_exact takes 3 to 8 pairs, got {len(rx)}")
    r = float(rx @ ry / norm)
    perms = [float(rx @ ry[list(p)] / norm) for p in itertools.permutations(range(len(ry)))]
    return r, float(np.mean(np.abs(perms) >= abs(r) - 1e-12))


SAMPLED = 100_000  # orderings drawn for a permutation p beyond spearman_exact's 8 pairs


def spearman_sampled(x, y, seed: int = 0) -> tuple[float, float]:
    """Spearman's ρ and its two-sided permutation p over SAMPLED seeded orderings of y: the
    exact test's estimate where enumerating every ordering is too many."""
    rx, ry, norm = _centred_ranks(x, y)
    r = float(rx @ ry / norm)
    orders = np.argsort(np.random.default_rng(seed).random((SAMPLED, len(ry))), axis=1)
    return r, float(np.mean(np.abs(ry[orders] @ rx / norm) >= abs(r) - 1e-12))


def spearman_test(x, y) -> tuple[float, float, str]:
    """(ρ, two-sided permutation p, how p was found) for 3 or more pairs: every ordering up to
    8 pairs (spearman_exact), a seeded sample of them beyond (spearman_sampled)."""
    if len(x) <= 8:
        return (*spearman_exact(x, y), "exact permutation p")
    return (*spearman_sampled(x, y), f"permutation p over {SAMPLED:,} seeded orderings")


def chaos_and_falls(results: dict, falls: dict[str, dict] | None = None) -> str:
    """docs/gait.md's block: the largest Lyapunov exponent beside the pooled fall rate from
    rest, for every analysed gait whose falls were measured over seed blocks (`falls`, by
    default fall_measurements()), and the rank correlation of the two (an observation made on
    this table, see docs/gait.md)."""
    from ferl_drake.resources import checkout_script

    pooled = checkout_script("analysis/robust.py").pooled
    falls = fall_measurements() if falls is None else falls
    rows, lam, rate = [], [], []
    for name, d in sorted(results.items()):
        exp = d.get("lyapunov", {})
        if "interval" not in exp or name not in falls:
            continue
        r, lo, hi, _ = pooled(falls[name])
        lam.append(exp["per_second"])
        rate.append(r)
        rows.append(f"| {name} | {exp['per_second']:+.2f} ({exp['interval'][0]:+.2f} to "
                    f"{exp['interval'][1]:+.2f}) | {100 * r:.1f} % ({100 * lo:.1f}–"
                    f"{100 * hi:.1f}), {sum(b['episodes'] for b in falls[name]['blocks'])} "
                    f"episodes |")
    if not rows:
        return "No analysed gait has its falls measured over seed blocks yet."
    head = ["| policy | largest Lyapunov exponent 1/s (95 % CI) | pooled falls from rest "
            "(95 % CI) |", "|---|---|---|"]
    if len(rows) < 3:
        return "\n".join(head + rows + ["", "Too few gaits for a rank correlation."])
    r, p, how = spearman_test(lam, rate)
    return "\n".join(head + rows + [
        "", f"Spearman's ρ between the exponent and the fall rate: {r:+.2f} over {len(rows)} "
        f"gaits ({how} = {p:.3f}, two-sided)."])


def figure(results: dict, gaits: dict, path: Path) -> None:
    from ferl_drake.figures import plt, save_figure

    names = [n for n in results if "lyapunov" in results[n]
             and "interval" in results[n]["lyapunov"]]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.8))
    for i, n in enumerate(names):
        lam = results[n]["lyapunov"]
        lo, hi = lam["interval"]
        a1.errorbar(lam["per_second"], i, xerr=[[lam["per_second"] - lo], [hi - lam["per_second"]]],
                    fmt="o", color="tab:red" if lo > 0 else "tab:blue", capsize=3)
        floor = results[n]["residual_floor"]
        ks = [int(k) for k in floor]
        a2.semilogy(ks, [floor[str(k)] for k in ks], "o-", label=n, lw=1, ms=3)
    a1.axvline(0, color="k", lw=0.8)
    a1.set_yticks(range(len(names)), [f"{n} ({gaits.get(n, '?')})" for n in names], fontsize=7)
    a1.set_xlabel("largest Lyapunov exponent of the stride map (1/s, 95 % CI)")
    a2.axhline(1e-8, color="k", ls="--", lw=0.8)
    a2.text(1, 1.5e-8, "orbit found below this", fontsize=7)
    a2.set_xlabel("orbit period k (strides)")
    a2.set_ylabel("relative residual Newton reached")
    a2.legend(fontsize=6)
    fig.suptitle("Learned gaits as dynamical systems (unit-quaternion physics)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=210.0)
    ap.add_argument("--orbit-evaluations", type=int, default=None,
                    help="map evaluations each period's orbit search may spend (default: "
                         "gait/dynamics.py's ORBIT_EVALUATIONS)")
    ap.add_argument("--only", default=None,
                    help="glob of policy names to (re)run; default: those not in the cache")
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.figures import cached_results, write_doc_blocks

    gaits = gaits_to_analyse()
    from ferl_drake.gait.dynamics import ORBIT_EVALUATIONS
    from ferl_drake.gait.stride import older_bootstrap

    if args.orbit_evaluations is None:
        args.orbit_evaluations = ORBIT_EVALUATIONS
    want = settings(args.seconds, args.orbit_evaluations)
    results, todo = cached_results(CACHE, list(gaits), only=args.only,
                                   valid=lambda d: d.get("settings") == want and (
                                       "error" in d.get("stride_estimate", {})
                                       or not older_bootstrap(d["stride_estimate"])))
    print(f"{len(todo)} gaits to run: {todo}", flush=True)
    for name in todo:
        results[name] = json.loads(json.dumps(measure(name, args.seconds, args.orbit_evaluations),
                                              default=float))
        atomic.write_json(CACHE, dict(sorted(results.items())))  # a kill loses one policy
        print(table_row(name, gaits[name], results[name]), flush=True)
    results = dict(sorted(results.items()))
    figure(results, gaits, ROOT / "docs" / "figures" / "gait_dynamics.png")
    table_ = table(results, gaits)
    write_doc_blocks(ROOT / "docs" / "gait.md", {"gait-dynamics": table_,
                                                 "chaos-and-falls": chaos_and_falls(results)})
    print(table_)


if __name__ == "__main__":
    main()
