"""Falls against the foot–ground friction: the judged 8 M policies over K's range → docs/falls.md.

    python analysis/friction.py [--only GLOB] [--episodes 50] [--table-only]

Candidate K (docs/evaluation.md, the robust setting) trains its 16 envs at foot–ground μ from
0.5 to 1.8 (`env.frictions`), the model's own 1.0 among them, and is judged in the nominal
plant; the judge's sim-to-sim part asks it for μ × 0.6 and × 1.5. This study asks what the
judge does not: whether a policy trained across frictions holds at each low friction it met,
against the peers trained at 1.0 alone. Each policy of the two cases the robust goal names
(the runner's shipped ds0 setting and ferl_fixed's paper setting, seeds 0–2: the peers of
analysis/robust.py) and each shipped K policy runs the evaluation protocol's episodes (10 s
from rest, seeds from EVAL_SEED) with only the foot–ground μ changed
(`PlantOptions.effective_friction`). A μ's measurement is taken from
docs/figures/evaluation.json where `ferl evaluate`'s protocol has run it already (nominal,
"friction ×0.6", "friction ×1.5": the same seeds and episodes), so it is not run twice.
Cached in docs/figures/friction.json; the block ``friction`` in docs/falls.md and the figure
docs/figures/friction.png (analysis/plant_step.py's table and figure, swept over μ).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from ferl_drake.resources import checkout_script, policy_run_name

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "friction.json"
FIGURE = ROOT / "docs" / "figures" / "friction.png"
DOC = ROOT / "docs" / "falls.md"
POLICIES = ROOT / "models" / "policies"
# K's training range's low end, where the runners fall (the judge's ×0.6 among them), the
# model's own μ and the judge's ×1.5.
FRICTIONS = (0.5, 0.6, 0.7, 0.85, 1.0, 1.5)
NOMINAL = 1.0  # the model's own foot–ground μ (PlantOptions.effective_friction None)
# evaluation.json's variants that change no more than the friction (or nothing)
_EVALUATED = ("nominal", "friction ×0.6", "friction ×1.5")


def _robust():
    return checkout_script("analysis/robust.py")


def _sweep():
    return checkout_script("analysis/plant_step.py")


def policies() -> list[str]:
    """Case by case (the runner first), the peers (the case's judged setting, seeds 0–2) and
    the shipped policies of K and of its combinations (C+K), which train across its
    frictions."""
    from ferl_drake.manifest import load_manifest

    robust = _robust()
    shipped = set(load_manifest())
    with_k = [c for c in robust.CANDIDATES if "K" in c.split("+")]
    names = [n for case in robust.SETTINGS
             for n in [robust.setting_name(case, s) for s in range(3)]
             + [n for c in with_k if robust.ONE_CASE.get(c, case) == case
                for n in robust.candidate_names(c, case)]]
    return [n for n in names if n in shipped]


def trained_frictions(name: str) -> list[float]:
    """The foot–ground μ a shipped policy's run trained at (its shipped config's
    env.frictions; the model's own μ where that is empty)."""
    from ferl_drake.training.config import load_config

    run = policy_run_name(name)  # whose config ships beside it
    return [float(x) for x in load_config(POLICIES / f"{run}.config.yaml").env.frictions] \
        or [NOMINAL]


def _mu(ev: dict) -> float:
    mu = ev["plant"].get("effective_friction")
    return NOMINAL if mu is None else float(mu)


def reused(name: str, mu: float, episodes: int, evaluated: dict) -> dict | None:
    """evaluation.json's measurement of the policy at this μ, where it is this one (the same
    seeds and episodes, the paper's plant step and contact solve, no domain change)."""
    from ferl_drake.evaluation.evaluate import EVAL_SEED

    for variant in _EVALUATED:
        ev = evaluated.get(f"{name}|{variant}")
        if ev and ev["episodes"] == episodes and ev["seed"] == EVAL_SEED and \
                abs(_mu(ev) - mu) < 1e-12 and ev["plant"]["time_step"] == 0.01 and \
                ev["plant"]["discrete_contact_approximation"] == "lagged" and \
                not ev.get("variant", {}).get("domain"):
            return _sweep()._entry(ev)
    return None


def run(name: str, mu: float, episodes: int) -> dict:
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.evaluation.evaluate import EVAL_SEED, evaluate
    from ferl_drake.resources import shipped_policy

    pf = PolicyFile.load(shipped_policy(name))
    options = dataclasses.replace(pf.plant_options, effective_friction=mu)
    ev = evaluate(pf, episodes, EVAL_SEED, plant_options=options)
    return _sweep()._entry({**dataclasses.asdict(ev), "plant": {"effective_friction": mu}})


def _trained(r: dict) -> str:
    mus = r["trained_frictions"]
    return f"μ {mus[0]:g}" if len(mus) == 1 else f"μ {min(mus):g}–{max(mus):g}"


def table(results: dict) -> str:
    return _sweep().sweep_table(
        results, FRICTIONS, lambda mu: f"μ {mu:g}", _trained,
        "Falls from rest (Wilson 95 %), steady speed after 2 s and the main gait with its "
        "share, per foot–ground μ (the model's own 1.0); the 0.01-s plant and its contact "
        "solve throughout.")


def figure(results: dict) -> None:
    _sweep().sweep_figure(results, FRICTIONS, lambda r: len(r["trained_frictions"]) > 1, FIGURE,
                          "foot–ground μ (the model's own 1.0)",
                          "Falls against the friction (Wilson 95 %; dashed: trained across μ)")


def first(name: str) -> dict:
    return {"trained_frictions": trained_frictions(name)}


BLOCK, VALUES, WHAT = "friction", FRICTIONS, "frictions"


if __name__ == "__main__":
    _sweep().sweep_main(sys.modules[__name__])
