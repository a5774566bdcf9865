"""The shipped policies under the evaluation protocol, the 8 M ones sim-to-sim: docs/evaluation.md.

    python analysis/evaluation_table.py [--episodes 50] [--processes 2]

Every shipped policy: `ferl_drake.training.evaluate.evaluate` (50 deterministic episodes, seeds
10,000–10,049, Wilson and bootstrap 95 % intervals, the gait class of every episode), each
claim of the paper judged by the criterion written in docs/evaluation.md before the run; the
three 8 M policies also under every SIM_TO_SIM variant. Writes docs/evaluation.md and
docs/figures/evaluation.json.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time
from pathlib import Path

ROOT = Path(__file__).parents[1]
POLICIES = ROOT / "models" / "policies"
# (policy, the paper's gait, the paper's speed in m/s)
CLAIMS = [("rl_3.6M", "hop", 2.7), ("rl_8M", "hop", 4.3), ("ferl_fixed_2.4M", "walk", 1.7),
          ("ferl_fixed_8M", "skip", 3.0), ("ferl_varied_2.4M", "walk", 2.2),
          ("ferl_varied_8M", "run", 4.3)]


def _job(args):
    import ferl_drake  # noqa: F401  (threads, env id)
    from ferl_drake.training.evaluate import evaluate, evaluate_variant

    name, variant, episodes = args
    path = POLICIES / f"{name}.pt"
    t0 = time.perf_counter()
    ev = evaluate_variant(path, variant, episodes) if variant else evaluate(path, episodes)
    return name, variant, ev.to_dict(), time.perf_counter() - t0


def pct(x):
    return f"{100 * x:.0f} %"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "docs" / "evaluation.md"))
    args = ap.parse_args()
    from ferl_drake.training.evaluate import SIM_TO_SIM

    jobs = [(name, None, args.episodes) for name, _, _ in CLAIMS]
    jobs += [(name, v, args.episodes) for name, _, _ in CLAIMS if name.endswith("8M")
             for v in SIM_TO_SIM if not v.startswith("nominal")]
    results = {}
    with mp.get_context("spawn").Pool(args.processes) as pool:
        for name, variant, ev, secs in pool.imap_unordered(_job, jobs):
            results[(name, variant)] = ev
            print(f"{name} {variant or 'nominal'}: falls {ev['fall_rate']:.0%}, "
                  f"{ev['mean_vx']:.2f} m/s, {secs:.0f} s", flush=True)
    lines = ["| policy | falls (95 % CI) | speed m/s (95 % CI) | paper m/s | ratio | return "
             "(95 % CI) | gait classes of the episodes | paper | claim holds | T_step "
             "median (5–95 %) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, gait, speed in CLAIMS:
        ev = results[(name, None)]
        share = ev["gait_share"]
        holds = share.get(gait, 0.0) >= 0.5
        lo, hi = ev["fall_ci"]
        vlo, vhi = ev["vx_ci"]
        rlo, rhi = ev["return_ci"]
        p = ev["t_step_percentiles"]
        t_step = "—" if name.startswith("rl") else \
            f"{p[2] * 1e3:.0f} ms ({p[0] * 1e3:.0f}–{p[4] * 1e3:.0f})"
        lines.append(
            f"| {name} | {pct(ev['fall_rate'])} ({pct(lo)}–{pct(hi)}) | {ev['mean_vx']:.2f} "
            f"({vlo:.2f}–{vhi:.2f}) | {speed} | {ev['mean_vx'] / speed:.2f} | "
            f"{ev['mean_return']:,.0f} ({rlo:,.0f}–{rhi:,.0f}) | "
            f"{', '.join(f'{g} {pct(s)}' for g, s in share.items())} | {gait} | "
            f"{'**yes**' if holds else 'no'} | {t_step} |")
    table = "\n".join(lines)
    sim = ["| policy | " + " | ".join(SIM_TO_SIM) + " |",
           "|---|" + "---|" * len(SIM_TO_SIM)]
    for name, _, _ in CLAIMS:
        if not name.endswith("8M"):
            continue
        cells = []
        for v in SIM_TO_SIM:
            ev = results[(name, None if v.startswith("nominal") else v)]
            cells.append(f"{pct(ev['fall_rate'])} (≤ {pct(ev['fall_ci'][1])}), "
                         f"{ev['mean_vx']:.2f} m/s")
        sim.append(f"| {name} | " + " | ".join(cells) + " |")
    doc = Path(args.out)
    text = doc.read_text() if doc.exists() else ""
    for key, body in (("evaluation-table", table), ("sim-to-sim", "\n".join(sim))):
        begin, end = f"<!-- {key}:begin -->", f"<!-- {key}:end -->"
        block = f"{begin}\n{body}\n{end}"
        text = text[: text.index(begin)] + block + text[text.index(end) + len(end):] \
            if begin in text else text + "\n" + block + "\n"
    from ferl_drake import atomic

    atomic.write_text(doc, text)
    atomic.write_json(ROOT / "docs" / "figures" / "evaluation.json",
                      {f"{n}|{v or 'nominal'}": ev for (n, v), ev in results.items()})
    print(table)
    print("\n".join(sim))


if __name__ == "__main__":
    main()
