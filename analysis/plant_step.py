"""Falls against the plant's step: the judged 8 M policies in finer plants → docs/falls.md.

    python analysis/plant_step.py [--only GLOB] [--episodes 50]

The paper simulates at "a fixed timestep of 0.01 s", one plant step per control tick, and
every paper-faithful policy here trained so. Each policy of the two cases the robust goal
names (the runner's shipped ds0 setting and ferl_fixed's paper setting, seeds 0–2: the
peers of analysis/robust.py) runs the evaluation protocol's episodes (10 s from rest, seeds
from EVAL_SEED) with only its plant's step changed — 0.01 s (its own), 0.005 s and 0.0025 s —
the 0.01-s control period, the observation and the policy kept. The robust candidate G's
policies (trained at 0.0025 s, docs/evaluation.md) run the same steps once shipped: whether
what they learned needs the finer plant; so do I's (trained across the three steps): whether
they hold in each. A step's measurement is taken from
docs/figures/evaluation.json where `ferl evaluate`'s protocol has run it already (the
nominal and "0.005 s plant step" variants: the same seeds and episodes), so it is not run
twice. Cached in docs/figures/plant_step.json; the block ``plant-step`` in docs/falls.md and
the figure docs/figures/plant_step.png.
"""

from __future__ import annotations

import argparse
import dataclasses
import fnmatch
import json
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "plant_step.json"
FIGURE = ROOT / "docs" / "figures" / "plant_step.png"
DOC = ROOT / "docs" / "falls.md"
EVALUATION = ROOT / "docs" / "figures" / "evaluation.json"
STEPS = (0.01, 0.005, 0.0025)
# evaluation.json's variants that change no more than the plant's step (or nothing)
_EVALUATED = ("nominal", "0.005 s plant step")


def _robust():
    from ferl_drake.resources import checkout_script

    return checkout_script("analysis/robust.py")


def policies() -> list[str]:
    """The peers (each case's judged setting, seeds 0–2), and the shipped policies of the
    candidates that change the plant step (G, I, D+I)."""
    from ferl_drake.manifest import load_manifest

    robust = _robust()
    shipped = set(load_manifest())
    names = [robust.setting_name(case, s) for case in robust.SETTINGS for s in range(3)]
    names += [n for c in ("G", "I", "D+I") for case in robust.SETTINGS
              for n in robust.candidate_names(c, case)]
    return [n for n in names if n in shipped]


def _entry(ev: dict) -> dict:
    falls = int(round(ev["fall_rate"] * ev["episodes"]))
    gaits = ev["gait_share"]
    main = max(gaits, key=gaits.get) if gaits else "none"
    return {"episodes": ev["episodes"], "seed": ev["seed"], "falls": falls,
            "steady_vx": ev["steady_vx"], "main_gait": main, "main_share": gaits.get(main, 0.0),
            "sim_errors": ev.get("sim_errors", 0)}


def reused(name: str, step: float, episodes: int, evaluated: dict) -> dict | None:
    """evaluation.json's measurement of the policy at this step, where it is this one (the
    same seeds and episodes, the plant's step as asked)."""
    from ferl_drake.evaluation.evaluate import EVAL_SEED

    for variant in _EVALUATED:
        ev = evaluated.get(f"{name}|{variant}")
        if ev and ev["episodes"] == episodes and ev["seed"] == EVAL_SEED and \
                ev["plant"]["time_step"] == step and not ev.get("variant", {}).get("domain"):
            return _entry(ev)
    return None


def run(name: str, step: float, episodes: int) -> dict:
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.evaluation.evaluate import EVAL_SEED, evaluate
    from ferl_drake.resources import shipped_policy

    pf = PolicyFile.load(shipped_policy(name))
    ev = evaluate(pf, episodes, EVAL_SEED,
                  plant_options=dataclasses.replace(pf.plant_options, time_step=step))
    return _entry({**dataclasses.asdict(ev), "plant": {"time_step": step}})


def key(v: float) -> str:
    """A swept value's key in a policy's cached result."""
    return f"{v:g}"


def sweep_table(results: dict, values, head, label, caption: str) -> str:
    """A policy-by-value table of falls (Wilson 95 %), steady speed and main gait, then each
    setting's seeds pooled per value. ``head(v)``: a value's heading; ``label(r)``: what a
    policy's row names beside it (e.g. the plant it trained in). analysis/friction.py makes
    its table with it too."""
    from ferl_drake.evaluation.evaluate import wilson

    def cell(r):
        if r is None:
            return "—"
        lo, hi = wilson(r["falls"], r["episodes"])
        vx = r["steady_vx"]  # NaN where every episode fell before the steady window
        speed = f"{vx:.2f} m/s" if vx == vx else "no steady speed (all fell first)"
        return (f"{100 * r['falls'] / r['episodes']:.0f} % ({100 * lo:.0f}–{100 * hi:.0f}), "
                f"{speed}, {r['main_gait']} {100 * r['main_share']:.0f} %")

    heads = " | ".join(head(v) for v in values)
    rows = [f"| policy (trained at) | {heads} |", "|---|" + "---|" * len(values)]
    pooled: dict[tuple[str, float], list[int]] = {}
    for name, r in sorted(results.items()):
        rows.append(f"| {name} ({label(r)}) | " + " | ".join(
            cell(r.get(key(v))) for v in values) + " |")
        group = name.rsplit("_s", 1)[0]
        for v in values:
            if (m := r.get(key(v))) is not None:
                k, n = pooled.setdefault((group, v), [0, 0])
                pooled[group, v] = [k + m["falls"], n + m["episodes"]]
    lines = []
    for g in sorted({g for g, _ in pooled}):
        parts = []
        for v in values:
            if (g, v) in pooled:
                k, n = pooled[g, v]
                lo, hi = wilson(k, n)
                parts.append(f"{head(v)} {100 * k / n:.1f} % ({100 * lo:.1f}–{100 * hi:.1f}, "
                             f"{k} of {n})")
        lines.append(f"- {g}_s*, pooled over its seeds: " + "; ".join(parts) + ".")
    return "\n".join(rows + ["", caption, ""] + lines)


def table(results: dict) -> str:
    return sweep_table(results, STEPS, lambda s: f"{s:g} s",
                       lambda r: f"{r['trained_step']:g} s",
                       "Falls from rest (Wilson 95 %), steady speed after 2 s and the main gait "
                       "with its share, per plant step; the control period 0.01 s throughout.")


def sweep_figure(results: dict, values, other, path: Path, xlabel: str, title: str,
                 log: bool = False) -> None:
    """Falls against the swept value, a line per policy (red the runner, blue ferl_fixed;
    dashed with open markers where ``other(r)``: trained in other plants than the paper's)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ferl_drake.evaluation.evaluate import wilson

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    colours = {"ferl_varied": "tab:red", "ferl_fixed": "tab:blue"}
    for name, r in sorted(results.items()):
        xs, ys, los, his = [], [], [], []
        for v in values:
            if (m := r.get(key(v))) is not None:
                lo, hi = wilson(m["falls"], m["episodes"])
                p = m["falls"] / m["episodes"]
                xs.append(v)
                ys.append(100 * p)
                los.append(100 * (p - lo))
                his.append(100 * (hi - p))
        case = "ferl_varied" if name.startswith("ferl_varied") else "ferl_fixed"
        dashed = other(r)
        seed = int(name.rsplit("_s", 1)[1].split("_")[0])
        ax.errorbar(xs, ys, yerr=[los, his], marker="os^v"[seed % 4], capsize=3,
                    color=colours[case], ls="--" if dashed else "-", alpha=0.8, label=name,
                    markerfacecolor="white" if dashed else colours[case])
    if log:
        ax.set_xscale("log")
        ax.set_xticks(values, [f"{v:g}" for v in values])
        ax.minorticks_off()
        ax.invert_xaxis()
    ax.set_xlabel(xlabel)
    ax.set_ylabel("falls in 10-s episodes from rest (%)")
    ax.set_title(title)
    ax.legend(fontsize=6.5, ncol=2)
    fig.tight_layout()
    from ferl_drake import atomic

    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def figure(results: dict) -> None:
    sweep_figure(results, STEPS, lambda r: r["trained_step"] != STEPS[0],
                 FIGURE, "plant step (s); control period 0.01 s",
                 "Falls against the plant step (Wilson 95 %)", log=True)


def sweep_args(doc: str, what: str):
    """The command line of a sweep script (this one, analysis/friction.py)."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--only", help=f"glob of policy names to (re)run; default: {what} not cached")
    ap.add_argument("--episodes", type=int, default=50, help=f"episodes per {what[:-1]} "
                                                             "(default 50, the protocol's)")
    ap.add_argument("--table-only", action="store_true", help="run nothing: block and figure "
                                                              "from the cache")
    args = ap.parse_args()
    if args.episodes < 1:
        ap.error(f"--episodes must be ≥ 1, got {args.episodes}")
    return args


def measure_sweep(args, cache: Path, names: list[str], values, first, reused, run) -> dict:
    """Each policy at each value not yet in ``cache`` (all of a policy's under ``--only``):
    ``reused(name, v, episodes, evaluated)`` where evaluation.json has it, else ``run(name, v,
    episodes)``; a new policy's entry starts as ``first(name)``. Saved after each value, so a
    stopped sweep goes on where it stopped."""
    from ferl_drake import atomic

    cached = json.loads(cache.read_text()) if cache.is_file() else {}
    evaluated = json.loads(EVALUATION.read_text()) if EVALUATION.is_file() else {}
    results = {n: cached[n] for n in names if n in cached}
    for name in [] if args.table_only else names:
        redo = bool(args.only) and fnmatch.fnmatch(name, args.only)
        if args.only and not redo:
            continue
        if name not in results or redo:
            results[name] = first(name)
        for v in values:
            if key(v) in results[name] and not redo:
                continue
            m = None if redo else reused(name, v, args.episodes, evaluated)
            results[name][key(v)] = m if m is not None else run(name, v, args.episodes)
            print(name, key(v), results[name][key(v)], flush=True)
            atomic.write_text(cache, json.dumps(results, indent=1) + "\n")  # resumable
    return results


def _trained_step(name: str) -> dict:
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.resources import shipped_policy

    return {"trained_step": PolicyFile.load(shipped_policy(name)).plant_options.time_step}


def sweep_main(m) -> None:
    """A sweep script's whole run, from its module ``m``: its docstring, BLOCK, VALUES
    (named ``what`` in its help), CACHE, DOC, FIGURE, policies(), first(), reused(), run(),
    table() and figure()."""
    from ferl_drake.figures import write_doc_blocks

    args = sweep_args(m.__doc__, m.WHAT)
    results = measure_sweep(args, m.CACHE, m.policies(), m.VALUES, m.first, m.reused, m.run)
    if results:
        write_doc_blocks(m.DOC, {m.BLOCK: m.table(results)})
        m.figure(results)
        print(f"wrote {m.DOC} and {m.FIGURE}")


BLOCK, VALUES, WHAT, first = "plant-step", STEPS, "steps", _trained_step


if __name__ == "__main__":
    sweep_main(sys.modules[__name__])
