"""The quadruped's claims Q1–Q3 judged on its shipped policies (docs/evaluation.md#the-quadruped).

    python analysis/quadruped.py [--only GLOB]

Every current quadruped policy of the manifest (``quadruped_<case>_s<seed>_<milestone>``) runs
the protocol (ferl_drake/evaluation/robot.py: 50 episodes of 10 s on seeds 10,000+); the
results are cached in docs/figures/quadruped.json and judged by the criteria written before
the runs; block ``quadruped`` in docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
from pathlib import Path

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "quadruped.json"
DOC = ROOT / "docs" / "evaluation.md"  # the claims with their criteria
RESULTS_DOC = ROOT / "docs" / "results.md"
CURVES = ROOT / "docs" / "figures" / "quadruped_reward_bands.png"
FIXED_T_STEP = 0.25  # s, models/robots/quadruped.yaml
TOO_MANY_FALLS = 0.5


def share(ev: dict, gait: str) -> float:
    return ev["gaits"].get(gait, 0) / ev["episodes"]


def main_gait_without_falls(ev: dict) -> str:
    rest = {g: k for g, k in ev["gaits"].items() if g != "fall"}
    return max(rest, key=rest.get) if rest else "fall"


# Q2's outcome for a seed whose verdict hangs on its ferl_fixed seed, not trained yet
WAITS = "waits"


def passes(claim: str, ev: dict, fixed: dict | None = None) -> bool | str | None:
    """Q1/Q2/Q3 for one seed's 8 M evaluation (Q2 needs the same seed's ferl_fixed one); None:
    the seed falls in more than half its episodes (no gait verdict); WAITS: Q2 passes only if
    it is faster than its ferl_fixed seed, which is not evaluated yet."""
    if ev["falls"] / ev["episodes"] > TOO_MANY_FALLS:
        return None
    if claim == "Q1":
        return share(ev, "trot") >= 0.5 and ev["mean_vx"] > 0.2
    if claim == "Q2":
        corr = ev.get("speed_period_correlation")
        if share(ev, "trot") < 0.5:
            return False
        if corr is not None and corr <= -0.3:
            return True
        if ev["mean_t_step"] >= FIXED_T_STEP:
            return False
        return WAITS if fixed is None else ev["mean_vx"] > fixed["mean_vx"]
    if claim == "Q3":
        return main_gait_without_falls(ev) != "trot"
    raise ValueError(f"unknown claim {claim!r}")


CLAIMS = {"Q1": ("ferl_fixed", "FERL fixed trots"),
          "Q2": ("ferl_varied", "FERL varied trots and shortens its period with speed"),
          "Q3": ("rl", "RL finds a gait that is not a trot")}


def verdicts(results: dict) -> dict:
    """Claim → (verdict, per-seed outcomes) over the 8 M policies in `results`."""
    out = {}
    for claim, (case, _) in CLAIMS.items():
        seeds = sorted(int(n.split("_s")[-1].split("_")[0]) for n in results
                       if n.startswith(f"quadruped_{case}_s") and n.endswith("_8M"))
        outcome = []
        for s in seeds:
            fixed = results.get(f"quadruped_ferl_fixed_s{s}_8M")
            outcome.append(passes(claim, results[f"quadruped_{case}_s{s}_8M"], fixed))
        held, waiting = sum(o is True for o in outcome), sum(o == WAITS for o in outcome)
        verdict = ("open" if len(seeds) < 3 or held < 2 <= held + waiting else
                   "holds" if held >= 2 else "fails")
        out[claim] = (verdict, outcome)
    return out


def table(results: dict) -> str:
    rows = ["| policy | falls (95 % CI) | gaits | speed m/s | T_step s | speed–period r | "
            "body on the ground |", "|---|---|---|---|---|---|---|"]
    for name, ev in sorted(results.items(), key=lambda x: (x[0] != PEER, x[0])):
        lo, hi = ev["falls_ci"]
        gaits = ", ".join(f"{g} {100 * k / ev['episodes']:.0f} %" for g, k in ev["gaits"].items())
        r, body = ev.get("speed_period_correlation"), ev.get("body_on_ground")
        # rl has no feedforward: the clock's period it reports steers nothing
        period = "—" if ev.get("case") == "rl" else f"{ev['mean_t_step']:.3f}"
        rows.append(f"| {name} | {100 * ev['falls'] / ev['episodes']:.0f} % ({100 * lo:.0f}–"
                    f"{100 * hi:.0f}) | {gaits} | {ev['mean_vx']:.2f} | "
                    f"{period} | {'—' if r is None else f'{r:+.2f}'} | "
                    f"{'—' if body is None else f'{100 * body:.0f} %'} |")
    rows += ["", "Their mean footfall patterns (episodes without a fall, after the first "
             "second; feet LF/RF/LH/RH, phases after LF's touchdown as a fraction of its "
             "stride; 1 stride per feedforward cycle is a gait that follows the trot state "
             "machine, 2 one that lands once per state):", "",
             "| policy | stride s | strides per feedforward cycle | duty factors | phases |",
             "|---|---|---|---|---|"]
    for name, ev in sorted(results.items(), key=lambda x: (x[0] != PEER, x[0])):
        f = ev.get("footfalls")
        if f is None:
            rows.append(f"| {name} | — | — | — | — |")
            continue
        per = "—" if f["strides_per_cycle"] is None else f"{f['strides_per_cycle']:.2f}"
        rows.append(f"| {name} | {f['period']:.3f} | {per} | "
                    f"{' / '.join(f'{d:.2f}' for d in f['duty'])} | "
                    f"{' / '.join(f'{x:.2f}' for x in f['phase'])} |")
    rows += ["", "| claim | case | verdict | per seed |", "|---|---|---|---|"]
    for claim, (verdict, outcome) in verdicts({k: v for k, v in results.items()
                                               if k != PEER}).items():
        case, text = CLAIMS[claim]
        per = ", ".join({True: "yes", False: "no", None: "falls",
                         WAITS: "waits for its ferl_fixed seed"}[o] for o in outcome) or "—"
        rows.append(f"| {claim}: {text} | {case} | **{verdict}** | {per} |")
    return "\n".join(rows)


PEER = "feedforward alone (zero feedback), ferl_fixed"


def zero_policy(case: str = "ferl_fixed"):
    """A policy file of the quadruped whose feedback is exactly zero (all weights 0): the
    feedforward alone, the peer every trained policy is read against."""
    import dataclasses

    import numpy as np

    from ferl_drake.control.actor import build_mlp
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.model import PlantOptions
    from ferl_drake.resources import robot_spec
    from ferl_drake.robot import spec_to_dict

    spec = robot_spec("quadruped")
    n_obs, n_act = spec.observation_size, len(spec.joints) + (case == "ferl_varied")
    net = build_mlp(n_obs, (8,), n_act, "tanh")
    return PolicyFile(state_dict={k: np.zeros(tuple(v.shape), np.float32)
                                  for k, v in net.state_dict().items()},
                      hidden=(8,), obs_dim=n_obs, act_dim=n_act, obs_mean=np.zeros(n_obs),
                      obs_var=np.ones(n_obs), activation="tanh", case=case,
                      model=spec.model, plant=dataclasses.asdict(PlantOptions()),
                      robot=spec_to_dict(spec))


def policies() -> list[str]:
    from ferl_drake.manifest import current

    return sorted(e.name for e in current() if e.name.startswith("quadruped_"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="glob of policy names to (re)run; default: those not cached")
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.evaluation.robot import evaluate_robot
    from ferl_drake.figures import write_doc_blocks
    from ferl_drake.resources import shipped_policy

    cached = json.loads(CACHE.read_text()) if CACHE.is_file() else {}
    names = policies()
    # an entry without the body-on-the-ground fraction (and its "drag" class) predates it:
    # measured again
    results = {n: cached[n] for n in [*names, PEER] if "body_on_ground" in cached.get(n, {})}
    if PEER not in results:  # the peer, measured once with the same protocol
        results[PEER] = evaluate_robot(zero_policy())
        atomic.write_text(CACHE, json.dumps(results, indent=1) + "\n")
    for name in names:
        if (fnmatch.fnmatch(name, args.only) if args.only else name not in results):
            results[name] = evaluate_robot(shipped_policy(name))
            atomic.write_text(CACHE, json.dumps(results, indent=1) + "\n")
            print(name, results[name], flush=True)
    block = {"quadruped": table(results)}
    write_doc_blocks(DOC, block)
    write_doc_blocks(RESULTS_DOC, block)
    plot_curves()
    print(f"wrote {DOC}, {RESULTS_DOC}")


def plot_curves() -> None:
    """The quadruped's reward curves over seeds, one band per case (its shipped runs)."""
    from ferl_drake.gait.report import plot_reward_bands
    from ferl_drake.resources import parse_policy_name

    bands: dict[str, list[Path]] = {}
    for p in sorted((ROOT / "models" / "policies").glob("quadruped_*_curves.csv")):
        info = parse_policy_name(p.stem.removesuffix("_curves"))
        bands.setdefault(f"quadruped, {info['case']}", []).append(p)
    if bands:
        plot_reward_bands(bands, CURVES)


if __name__ == "__main__":
    main()
