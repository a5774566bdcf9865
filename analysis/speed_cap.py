"""Did the speed cap do what it is for? Candidate L's policies' speed against their cap, and
their v_x spread, beside their peers' → docs/evaluation.md.

    python analysis/speed_cap.py [--only GLOB]

Candidate L (docs/evaluation.md, its registration) trains with the reward's v_x counted up to
a cap near each case's peers' speed. Beside the screening's rule, not part of it, its
registration asks whether the capped policies run at the cap and whether their speed swings
less within a stride than the peers'. Each policy (L's shipped 8 M seeds and each case's own
setting's seeds 0 and 1, its peers) runs the evaluation's episodes from rest (seeds 10,000+,
the protocol's crouch and plant) until one lasts the 10 s without a fall; over that episode's
3–10 s (the start from rest left out): the mean v_x, its standard deviation (the swing within
strides, and any drift), and the 5th and 95th percentiles. Cached per policy in
docs/figures/speed_cap.json; the block ``speed-cap``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ferl_drake.resources import checkout_script, policy_run_name

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "speed_cap.json"
POLICIES = ROOT / "models" / "policies"
FROM, EPISODE = 3.0, 10.0  # s: the window read, and the episode that must not fall
TRIES = 5  # evaluation episodes tried for one that does not fall


def _robust():
    return checkout_script("analysis/robust.py")


def policies() -> list[str]:
    """L's shipped 8 M seeds and each case's peers (its own setting's seeds 0 and 1)."""
    from ferl_drake.manifest import load_manifest

    robust, shipped = _robust(), set(load_manifest())
    names = [n for case in robust.SETTINGS
             for n in [robust.setting_name(case, s) for s in range(robust.SCREEN_SEEDS)]
             + robust.candidate_names("L", case)]
    return [n for n in names if n in shipped]


def trained_cap(name: str) -> float:
    """The speed cap a shipped policy's run trained with (its shipped config's env.speed_cap;
    0: the paper's uncapped reward)."""
    from ferl_drake.training.config import load_config

    run = policy_run_name(name)  # whose config ships beside it
    path = POLICIES / f"{run}.config.yaml"
    return float(load_config(path).env.speed_cap) if path.is_file() else 0.0


def spread(vx: np.ndarray, dt: float) -> dict:
    """v_x over [FROM, end) of one episode (a tick's speed at index k is at time (k + 1) dt):
    mean, standard deviation, 5th and 95th percentiles."""
    window = np.asarray(vx, float)[int(round(FROM / dt)) - 1:]
    if window.size < 2:
        raise ValueError(f"an episode of {len(vx)} ticks has no speeds after {FROM} s")
    p5, p95 = np.percentile(window, [5, 95])
    return {"mean": float(window.mean()), "sd": float(window.std()), "p5": float(p5),
            "p95": float(p95)}


def measure(name: str) -> dict:
    from ferl_drake.env import CONTROL_PERIOD

    series = checkout_script("analysis/falls.py").rollouts(name, TRIES)
    for k, (rows, fell) in enumerate(series):
        if not fell and len(rows) * CONTROL_PERIOD >= EPISODE - 1e-9:
            return {"cap": trained_cap(name), "episode": k, **spread(rows[:, 3],
                                                                      CONTROL_PERIOD)}
    return {"cap": trained_cap(name), "episode": None}


def table(results: dict) -> str:
    lines = ["| policy | reward's speed cap | episode read (of the evaluation's, from 0) | "
             f"v_x over {FROM:g}–{EPISODE:g} s: mean, sd | 5th–95th percentile |",
             "|---|---|---|---|---|"]
    for name, r in results.items():
        cap = f"{r['cap']:g} m/s" if r["cap"] else "none (the paper's)"
        if r["episode"] is None:
            lines.append(f"| {name} | {cap} | every one of the first {TRIES} fell | | |")
            continue
        lines.append(f"| {name} | {cap} | {r['episode']} | {r['mean']:.2f} m/s, "
                     f"{r['sd']:.2f} | {r['p5']:.2f}–{r['p95']:.2f} |")
    return "\n".join(lines)


def main():
    from ferl_drake.figures import measure_block, only_arguments

    args = only_arguments(__doc__)

    print(measure_block(CACHE, policies(), measure, table, ROOT / "docs" / "evaluation.md",
                        "speed-cap", only=args.only))


if __name__ == "__main__":
    main()
