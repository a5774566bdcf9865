"""Every shipped policy under the evaluation protocol, the claims per seed, sim-to-sim.

    python analysis/evaluation_table.py [--episodes 50] [--processes 2] [--only GLOB]

Every shipped policy (models/policies/<case>[_v2][_s<seed>]_<N>M.pt):
`ferl_drake.evaluation.evaluate.evaluate` (50 deterministic episodes, seeds 10,000–10,049,
Wilson and bootstrap 95 % intervals, the gait class of every episode); each 8 M policy also
under every SIM_TO_SIM variant. Each of the paper's claims is judged per seed by the criterion
written in docs/evaluation.md before the runs (`ferl_drake.evaluation.claims`), and per case over
seeds (≥ 2 of 3, with the mean and range over seeds; docs/figures/claims_over_seeds.png). Results
are cached in docs/figures/evaluation.json by policy name and variant: `--only` re-evaluates
the matching policies and keeps the others. Writes the tables between the markers of
docs/evaluation.md, and the verdicts, the over-seeds and the sim-to-sim tables into
docs/results.md too.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

from ferl_drake.evaluation.claims import CLAIMS, SEEDS, over_seeds, passes

ROOT = Path(__file__).parents[1]
POLICIES = ROOT / "models" / "policies"
CACHE = ROOT / "docs" / "figures" / "evaluation.json"
# The same protocol in the drifting-quaternion physics every shipped policy was trained in
# (PlantOptions(unit_quaternion=False)): the record from before the mend, kept for comparison.
DRIFTING = ROOT / "docs" / "figures" / "evaluation_drifting.json"
REPLACED = ROOT / "docs" / "figures" / "replaced.json"  # replaced files' results (ship_run.py)
FIGURE = ROOT / "docs" / "figures" / "claims_over_seeds.png"


def _job(args):
    import ferl_drake  # noqa: F401  (threads, env id)
    from ferl_drake.evaluation.evaluate import evaluate, evaluate_variant

    name, variant, episodes = args
    path = POLICIES / f"{name}.pt"
    t0 = time.perf_counter()
    ev = evaluate_variant(path, variant, episodes) if variant else evaluate(path, episodes)
    return name, variant, ev.to_dict(), time.perf_counter() - t0


def pct(x):
    return f"{100 * x:.0f} %"


def shipped() -> dict[str, dict]:
    """The manifest's current Ranger Max policies (a spec robot's are judged by its own
    script, e.g. analysis/quadruped.py): name -> case, group, seed, milestone."""
    from ferl_drake.manifest import current
    from ferl_drake.resources import parse_policy_name

    return {e.name: {**parse_policy_name(e.name), "case": e.case, "seed": e.seed,
                     "milestone": e.milestone, "group": e.group}
            for e in sorted(current(robot=None), key=lambda e: e.name)}


def trained_mended(name: str) -> bool:
    """Whether a shipped policy trained in the unit-quaternion physics: only those get
    sim-to-sim cells; a pre-mend policy's wait for its mended retraining (issue 22), its
    nominal row being the mend table's evidence."""
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.resources import shipped_policy

    return PolicyFile.load(shipped_policy(name)).trained_mended


def policy_table(results: dict, names: dict) -> str:
    lines = ["| policy | model (setting) | seed | falls (95 % CI; when) | speed m/s (95 % CI) | "
             "steady speed after 2 s | paper m/s | ratio: episode, steady | return (95 % CI) "
             "| gait classes of the episodes | paper | claim holds | T_step median (5–95 %) |",
             "|" + "---|" * 13]
    order = {"rl": 0, "ferl_fixed": 1, "ferl_varied": 2}
    for name, info in sorted(names.items(), key=lambda kv: (
            kv[1]["group"], order[kv[1]["case"]], kv[1]["steps"], kv[1]["seed"])):
        ev = results.get(f"{name}|nominal")
        if ev is None:
            continue
        claim = CLAIMS.get((info["case"], info["milestone"]))
        gait, speed = (claim.gait, claim.speed) if claim else ("—", float("nan"))
        share = ev["gait_share"]
        holds = claim is not None and passes(claim, share)
        lo, hi = ev["fall_ci"]
        vlo, vhi = ev["vx_ci"]
        rlo, rhi = ev["return_ci"]
        slo, shi = ev["steady_vx_ci"]
        p = ev["t_step_percentiles"]
        t_step = "—" if info["case"] == "rl" else \
            f"{p[2] * 1e3:.0f} ms ({p[0] * 1e3:.0f}–{p[4] * 1e3:.0f})"
        when = ev.get("fall_times") or ()  # absent from evaluations before it was recorded
        when = f"; at {min(when):.1f}–{max(when):.1f} s, median {np.median(when):.1f}" \
            if when else ""
        lines.append(
            f"| {name} | {info['group']} | {info['seed']} | {pct(ev['fall_rate'])} "
            f"({pct(lo)}–{pct(hi)}{when}) | {ev['mean_vx']:.2f} ({vlo:.2f}–{vhi:.2f}) | "
            f"{ev['steady_vx']:.2f} ({slo:.2f}–{shi:.2f}) | {speed} | "
            f"{ev['mean_vx'] / speed:.2f}, {ev['steady_vx'] / speed:.2f} | "
            f"{ev['mean_return']:,.0f} ({rlo:,.0f}–{rhi:,.0f}) "
            f"| {', '.join(f'{g} {pct(s)}' for g, s in share.items())} | {gait} | "
            f"{'**yes**' if holds else 'no'} | {t_step} |")
    return "\n".join(lines)


def _mended(ev: dict) -> bool:
    return ev.get("plant", {}).get("unit_quaternion") is True


def replaced_results() -> dict:
    """Policy name -> replaced file's SHA-256 -> its commit and cached results (ship_run.py)."""
    return json.loads(REPLACED.read_text()) if REPLACED.is_file() else {}


def mend_table(results: dict, drifting: dict, names: dict) -> str:
    """Each policy's nominal evaluation before (drifting quaternion) and after the mend: falls
    with Wilson 95 %, steady speed with bootstrap 95 %, main gait; `moved` where the new value
    lies outside the old one's interval. A policy retrained since (a mended retraining under
    its name) keeps the row of the file it replaced, so labelled."""
    lines = ["| policy | falls drifting → unit (95 % CI) | steady m/s drifting → unit (95 % CI) "
             "| main gait drifting → unit | moved outside the interval |",
             "|---|---|---|---|---|"]
    rows = [(name, name, results.get(f"{name}|nominal"), drifting.get(f"{name}|nominal"))
            for name in sorted(names)]
    for name, by_sha in sorted(replaced_results().items()):  # retrained: the old file's row
        for r in by_sha.values():
            c = r["caches"]
            rows.append((name, f"{name} (the file replaced at {r['commit'][:7]})",
                         c.get("evaluation.json", {}).get(f"{name}|nominal"),
                         c.get("evaluation_drifting.json", {}).get(f"{name}|nominal")))
    for name, label, new, old in sorted(rows, key=lambda r: (r[0], r[1] != r[0])):
        if new is None or old is None or not _mended(new):
            continue
        f = [(e["fall_rate"], *e["fall_ci"]) for e in (old, new)]
        v = [(e["steady_vx"], *e["steady_vx_ci"]) for e in (old, new)]
        g = [f"{max(e['gait_share'], key=e['gait_share'].get)} "
             f"{pct(max(e['gait_share'].values()))}" for e in (old, new)]
        moved = [what for what, (o, n) in (("falls", f), ("speed", v))
                 if not (o[1] <= n[0] <= o[2])]
        if g[0].split()[0] != g[1].split()[0]:
            moved.append("gait")
        lines.append(f"| {label} | {pct(f[0][0])} ({pct(f[0][1])}–{pct(f[0][2])}) → "
                     f"{pct(f[1][0])} ({pct(f[1][1])}–{pct(f[1][2])}) | "
                     f"{v[0][0]:.2f} ({v[0][1]:.2f}–{v[0][2]:.2f}) → {v[1][0]:.2f} "
                     f"({v[1][1]:.2f}–{v[1][2]:.2f}) | {g[0]} → {g[1]} | "
                     f"{', '.join(moved) or 'no'} |")
    return "\n".join(lines)


def _evaluations(results: dict, names: dict, group: str, claim) -> dict[int, dict]:
    """Seed -> nominal evaluation of the claim's policy in one group (model and setting)."""
    out = {}
    for name, i in names.items():
        if (i["case"], i["milestone"], i["group"]) == (claim.case, claim.milestone, group):
            ev = results.get(f"{name}|nominal")
            if ev is not None:
                out[i["seed"]] = ev
    return out


def verdict_table(results: dict, names: dict) -> str:
    """Claim × seed, per group (model and setting): the paper's gait's share of episodes,
    pass or fail; the case's verdict over seeds."""
    lines = ["| model (setting) | claim | paper m/s | seed 0 | seed 1 | seed 2 | over seeds |",
             "|---|---|---|---|---|---|---|"]
    for group in sorted({i["group"] for i in names.values()}):
        for claim in CLAIMS.values():
            evs = _evaluations(results, names, group, claim)
            if not evs:
                continue
            cells = []
            for seed in range(SEEDS):
                ev = evs.get(seed)
                if ev is None:
                    cells.append("—")
                    continue
                share = ev["gait_share"].get(claim.gait, 0.0)
                speed = claim.speed
                cells.append(f"{'**pass**' if passes(claim, ev['gait_share']) else 'fail'}: "
                             f"{claim.gait} {pct(share)}, "
                             f"{ev['mean_vx']:.2f} m/s ({ev['mean_vx'] / speed:.2f}×; steady "
                             f"{ev['steady_vx']:.2f}, {ev['steady_vx'] / speed:.2f}×), falls "
                             f"{pct(ev['fall_rate'])} (≤ {pct(ev['fall_ci'][1])})")
            s = over_seeds(claim, [evs[k] for k in sorted(evs)])
            text = {"holds": f"**holds** ({s['passes']} of {s['seeds']} seeds)",
                    "fails": f"**fails** ({s['passes']} of {s['seeds']} seeds pass)",
                    "open": f"open: {s['passes']} of {s['seeds']} pass; decided by 2 passes or "
                            "2 fails of 3 seeds"}[s["verdict"]]
            lines.append(f"| {group} | {claim.case} {claim.milestone}: {claim.gait} | "
                         f"{claim.speed} | " + " | ".join(cells) + f" | {text} |")
    return "\n".join(lines)


ABLATION = {  # (period, double stance) -> (case, group) of the 2 × 2 design
    ("fixed", "0.25 T_step"): ("ferl_fixed", "v2"),
    ("fixed", "one tick"): ("ferl_fixed", "v2 ds0"),
    ("varied", "0.25 T_step"): ("ferl_varied", "v2"),
    ("varied", "one tick"): ("ferl_varied", "v2 ds0")}


def ablation_table(results: dict, names: dict) -> str:
    """The double-stance × period design at 8 M (criteria in docs/evaluation.md, written
    before the runs): per cell each seed's main gait, the runs, steady speed, falls, T_step;
    then the verdict on the paper's explanation once every cell has 3 seeds."""
    lines = ["| period | double stance | seeds | main gait per seed | runs (≥ 50 % run) | "
             "steady speed m/s per seed | falls per seed | T_step median per seed |",
             "|---|---|---|---|---|---|---|---|"]
    runs = {}
    for (period, ds), (case, group) in ABLATION.items():
        evs = {i["seed"]: results[f"{n}|nominal"] for n, i in names.items()
               if (i["case"], i["group"], i["milestone"]) == (case, group, "8M")
               and f"{n}|nominal" in results}
        seeds = sorted(evs)
        if not seeds:
            lines.append(f"| {period} | {ds} | 0 (training) | — | — | — | — | — |")
            continue
        main = [max(evs[k]["gait_share"], key=evs[k]["gait_share"].get) for k in seeds]
        n_run = sum(evs[k]["gait_share"].get("run", 0.0) >= 0.5 for k in seeds)
        runs[(period, ds)] = (n_run, len(seeds))
        speeds = ", ".join(f"{evs[k]['steady_vx']:.2f}" for k in seeds)
        falls = ", ".join(pct(evs[k]["fall_rate"]) for k in seeds)
        t_steps = ", ".join(f"{evs[k]['t_step_percentiles'][2] * 1e3:.0f} ms" for k in seeds)
        lines.append(f"| {period} | {ds} | {', '.join(map(str, seeds))} | {', '.join(main)} | "
                     f"{n_run} of {len(seeds)} | {speeds} | {falls} | {t_steps} |")

    def cell_runs(key):
        """A cell of 3 seeds runs with ≥ 2 running seeds and does not with ≤ 1: decided as
        soon as 2 seeds run, or 2 do not (the third cannot change it); None: open."""
        n, m = runs.get(key, (0, 0))
        return True if n >= 2 else False if m - n >= 2 else None
    vf, vt = cell_runs(("varied", "one tick")), cell_runs(("varied", "0.25 T_step"))
    ff = cell_runs(("fixed", "one tick"))
    short = [f"{p} × {d}" for p, d in ABLATION if runs.get((p, d), (0, 0))[1] < 3]
    if None in (vf, vt, ff):
        verdict = ("**open**: the criteria judge cells of 3 seeds; "
                   + ", ".join(f"{p} × {d}: {runs.get((p, d), (0, 0))[1]} seeds"
                               for p, d in ABLATION))
    elif vf and not ff and not vt:
        verdict = ("**both are needed**: only the varied period with the one-tick double "
                   "stance runs")
    elif vf and not ff:
        verdict = "**the paper's explanation (the period) holds**"
    elif ff:
        verdict = "**the double stance explains the run** (fixed × one tick runs)"
    else:
        verdict = "**neither**: no cell runs"
    if short and None not in (vf, vt, ff):
        verdict += (f" — decided before every cell has 3 seeds ({', '.join(short)}: the "
                    f"missing seeds cannot change any cell's outcome; they complete the table)")
    return "\n".join(lines) + f"\n\nVerdict: {verdict}."


def readme_table(results: dict, names: dict) -> str:
    """The README's summary: each claim on its case's judged setting (SHIPPED_GROUPS), the
    verdict over seeds, each seed's speed once up to speed as a ratio to the paper's, falls."""
    from ferl_drake.resources import SHIPPED_GROUPS

    lines = ["| claim (paper) | setting | verdict over seeds | paper's gait, share per seed | "
             "speed once up to speed, per seed (× the paper's) | falls per seed (50 episodes) |",
             "|---|---|---|---|---|---|"]
    # ferl_varied also on the paper-faithful double stance (v2: 0.25 T_step), side by side
    rows = [(c, SHIPPED_GROUPS[c.case]) for c in CLAIMS.values()]
    rows += [(c, "v2") for c in CLAIMS.values() if c.case == "ferl_varied"]
    for claim, group in rows:
        evs = _evaluations(results, names, group, claim)
        if not evs:
            continue
        s = over_seeds(claim, [evs[k] for k in sorted(evs)])
        verdict = f"**{s['verdict']}**, {s['passes']} of {s['seeds']}"
        shares = ", ".join(pct(evs[k]["gait_share"].get(claim.gait, 0.0)) for k in sorted(evs))
        speeds = ", ".join(f"{evs[k]['steady_vx'] / claim.speed:.2f}×" for k in sorted(evs))
        falls = ", ".join(pct(evs[k]["fall_rate"]) for k in sorted(evs))
        where = {"v2 ds0": "v2, one-tick double stance (deviation)",
                 "v2": "v2" + (", 0.25 T_step double stance (the paper's)"
                               if claim.case == "ferl_varied" else "")}.get(group, group)
        lines.append(f"| {claim.case} {claim.gait}s at {claim.milestone} ({claim.speed} m/s) | "
                     f"{where} | {verdict} | {shares} | {speeds} | {falls} |")
    return "\n".join(lines)


def seeds_table(results: dict, names: dict) -> str:
    """Per group and claim with ≥ 2 seeds: mean and range over seeds."""
    def cell(d, f):
        return f"{f(d['mean'])} ({f(d['min'])}–{f(d['max'])})"

    lines = ["| model (setting) | claim | seeds | verdict | paper's gait, share of episodes | "
             "falls | speed m/s | × paper | steady speed m/s | × paper |",
             "|" + "---|" * 10]
    for group in sorted({i["group"] for i in names.values()}):
        for claim in CLAIMS.values():
            evs = _evaluations(results, names, group, claim)
            if len(evs) < 2:
                continue
            s = over_seeds(claim, [evs[k] for k in sorted(evs)])
            lines.append(
                f"| {group} | {claim.case} {claim.milestone}: {claim.gait} | {s['seeds']} | "
                f"{s['verdict']} ({s['passes']} of {s['seeds']}) | {cell(s['share'], pct)} | "
                f"{cell(s['falls'], pct)} | {cell(s['speed'], '{:.2f}'.format)} | "
                f"{cell(s['speed_ratio'], '{:.2f}'.format)} | "
                f"{cell(s['steady'], '{:.2f}'.format)} | "
                f"{cell(s['steady_ratio'], '{:.2f}'.format)} |")
    return "\n".join(lines)


def seeds_figure(results: dict, names: dict, path: Path) -> None:
    """Each claim of the current groups: every seed's steady speed over the paper's, and its
    falls, with the pass/fail of its gait."""
    import matplotlib.pyplot as plt

    from ferl_drake.figures import save_figure
    from ferl_drake.resources import SHIPPED_GROUPS as current
    claims = list(CLAIMS.values())
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for row, claim in enumerate(claims):
        evs = _evaluations(results, names, current[claim.case], claim)
        for seed, ev in sorted(evs.items()):
            ok = passes(claim, ev["gait_share"])
            y = row + (seed - 1) * 0.18
            kw = dict(marker="o" if ok else "x", color="tab:green" if ok else "tab:red", ms=7)
            axes[0].plot(ev["steady_vx"] / claim.speed, y, **kw)
            lo, hi = ev["fall_ci"]
            axes[1].errorbar(100 * ev["fall_rate"], y, xerr=[[100 * (ev["fall_rate"] - lo)],
                             [100 * (hi - ev["fall_rate"])]], capsize=2, **kw)
    axes[0].axvline(0.8, ls="--", c="gray", lw=1)
    axes[0].axvline(1.0, c="k", lw=0.8)
    axes[0].set_xlabel("steady speed (after 2 s) / the paper's")
    axes[1].axvline(10, ls="--", c="gray", lw=1)
    axes[1].set_xlabel("falls, % of 50 episodes (Wilson 95 %)")
    axes[0].set_yticks(range(len(claims)),
                       [f"{c.case} {c.milestone}: {c.gait} ({current[c.case]})" for c in claims])
    axes[0].invert_yaxis()
    for ax, goal in zip(axes, ("goal ≥ 0.8×", "goal ≤ 10 %")):
        ax.set_title(f"{goal} (dashed); o: the paper's gait, x: another", fontsize=9)
        ax.grid(alpha=0.3)
    fig.suptitle("The paper's claims over three training seeds (seeds 0, 1, 2 top to bottom)")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def sim_table(results: dict, names: dict) -> str:
    from ferl_drake.evaluation.evaluate import SIM_TO_SIM

    lines = ["| policy | " + " | ".join(SIM_TO_SIM) + " |", "|---|" + "---|" * len(SIM_TO_SIM)]
    for name, info in names.items():
        if info["milestone"] != "8M":
            continue
        cells = []
        for v in SIM_TO_SIM:
            ev = results.get(f"{name}|{'nominal' if v.startswith('nominal') else v}")
            cells.append("—" if ev is None else f"{pct(ev['fall_rate'])} (≤ "
                         f"{pct(ev['fall_ci'][1])}), {ev['mean_vx']:.2f} m/s")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def doc_blocks(results: dict, drifting: dict, names: dict) -> dict[str, str]:
    """Every block this script writes (docs/evaluation.md's, results.md's, the README's)."""
    return {"evaluation-table": policy_table(results, names),
            "verdicts": verdict_table(results, names),
            "over-seeds": seeds_table(results, names), "sim-to-sim": sim_table(results, names),
            "mend": mend_table(results, drifting, names),
            "ablation": ablation_table(results, names),
            "readme-verdicts": readme_table(results, names)}


def cached_blocks() -> dict[str, str]:
    """The blocks as the committed caches give them (what the docs must hold)."""
    names = shipped()
    cached = json.loads(CACHE.read_text()) if CACHE.is_file() else {}
    results = {k: v for k, v in cached.items() if k.split("|")[0] in names and _mended(v)}
    drifting = json.loads(DRIFTING.read_text()) if DRIFTING.is_file() else {}
    return doc_blocks(results, drifting, names)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--only", default=None, help="glob of policy names to (re)evaluate; "
                                                 "default: those not in the cache")
    ap.add_argument("--missing", action="store_true",
                    help="with --only: run only the matching evaluations not in the cache")
    ap.add_argument("--nominal-only", action="store_true",
                    help="run no sim-to-sim variants (their cached results are kept)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "evaluation.md"))
    ap.add_argument("--results", default=str(ROOT / "docs" / "results.md"))
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.evaluation.evaluate import SIM_TO_SIM

    names = shipped()
    cached = json.loads(CACHE.read_text()) if CACHE.is_file() else {}
    # Kept: entries of shipped policies run in the mended (unit-quaternion) physics.
    results = {k: v for k, v in cached.items() if k.split("|")[0] in names and _mended(v)}
    drifting = json.loads(DRIFTING.read_text()) if DRIFTING.is_file() else {}
    mended = {n for n, i in names.items() if i["milestone"] == "8M" and trained_mended(n)}
    wanted = [(n, None if v.startswith("nominal") else v) for n in names
              for v in SIM_TO_SIM if v.startswith("nominal") or n in mended]
    if args.nominal_only:
        wanted = [(n, v) for n, v in wanted if v is None]
    jobs = [(n, v, args.episodes) for n, v in wanted
            if (fnmatch.fnmatch(n, args.only) if args.only else True)
            and (args.only and not args.missing or f"{n}|{v or 'nominal'}" not in results)]
    print(f"{len(jobs)} evaluations to run, {len(wanted) - len(jobs)} cached", flush=True)
    if jobs:
        with mp.get_context("spawn").Pool(args.processes) as pool:
            for name, variant, ev, secs in pool.imap_unordered(_job, jobs):
                results[f"{name}|{variant or 'nominal'}"] = ev
                atomic.write_json(CACHE, results)  # a kill loses at most the running jobs
                print(f"{name} {variant or 'nominal'}: falls {ev['fall_rate']:.0%}, "
                      f"{ev['mean_vx']:.2f} m/s, {secs:.0f} s", flush=True)
    from ferl_drake.figures import write_doc_blocks

    blocks = doc_blocks(results, drifting, names)
    seeds_figure(results, names, FIGURE)
    readme = {"readme-verdicts": blocks.pop("readme-verdicts")}  # the README's alone
    write_doc_blocks(args.out, blocks)
    write_doc_blocks(ROOT / "README.md", readme)
    # docs/results.md carries the verdicts and the sim-to-sim table too, its summary's evidence
    write_doc_blocks(args.results, {k: blocks[k] for k in ("verdicts", "over-seeds",
                                                           "sim-to-sim", "ablation")})
    print("\n\n".join(blocks.values()))


if __name__ == "__main__":
    main()
