"""The seed spread of falls from rest: how much of the robust goal and its screening is a
training seed's draw → docs/evaluation.md.

    python analysis/seed_spread.py

Measures nothing: it reads the robust judge's cache (docs/figures/robust.json, the three
blocks of 100 ten-second episodes from rest of every judged seed) and models a setting's
seeds as draws around the setting's own rate. A seed's falls are binomial given its rate; its
rate's log-odds is the setting's plus a seed effect, normal with the one standard deviation σ
shared by every setting (a random-effects model; the settings' own rates are free). σ is
estimated from the settings judged on two seeds or more by the pooled within-setting variance
of the seeds' empirical log-odds less their mean sampling variance (a method-of-moments
estimate; 95 % interval from the χ² distribution of a variance). From it:

- what the goal asks: the chance that one seed of a setting whose median seed falls at a
  given rate meets the goal's rate from rest (robust.meets_rate on 300 episodes), and that
  three seeds all do;
- what the screening can see: the chance that a candidate whose median seed falls at a given
  fraction of its case's setting's (odds ratio) passes the rule's falls test
  (robust.falls_lower, two seeds pooled against the setting's measured seeds 0 and 1), the
  same for a screening of 2–4 seeds a side planned before any is trained, and the seeds a
  side a test with the seed as its unit would need;
- the cases' own settings' spread trained mended against the same settings trained before the
  mend (the replaced files of docs/figures/replaced.json; an F test of the two variances);
- whether training shows a seed's falls: Spearman's ρ between a run's mean training episode
  length near its end (its shipped curves) and its falls from rest;
- predictions, frozen when first made (docs/figures/seed_spread.json): for each screening
  that waits on one seed, the chance that the seed falls within what `robust.screening`
  allows, with the outcome beside it once that seed is judged.

The block ``seed-spread`` in docs/evaluation.md and the figure docs/figures/seed_spread.png.
"""

from __future__ import annotations

import argparse
import datetime
import functools
import json
import math
from pathlib import Path

import numpy as np

from ferl_drake.resources import checkout_script

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "seed_spread.json"
FIGURE = ROOT / "docs" / "figures" / "seed_spread.png"
DOC = ROOT / "docs" / "evaluation.md"
EPISODES = 300  # a judged seed's falls from rest: three blocks of 100
MEDIANS = (0.0025, 0.005, 0.01, 0.02, 0.04, 0.08)  # a setting's median seed's fall rate
ODDS_RATIOS = (1.0, 0.5, 0.25, 0.1, 0.03)  # a candidate's median against its setting's
TRAINING_TAIL = 1_000_000  # steps: a run's last, whose training episodes are read
DESIGN_SEEDS, DESIGN_ODDS = (2, 3, 4), (1.0, 0.5, 0.25, 0.1)  # screenings not yet run
_NODES, _WEIGHTS = np.polynomial.hermite_e.hermegauss(80)  # ∫ f(z) φ(z) dz = Σ w f(z) / √2π
_WEIGHTS = _WEIGHTS / math.sqrt(2 * math.pi)


@functools.cache
def _robust():
    return checkout_script("analysis/robust.py")


@functools.cache
def _blocks():
    return checkout_script("analysis/fall_blocks.py")


def _last(passes, n: int) -> int:
    """The largest k in 0 … n with passes(k), −1 where none: passes holds up to a k and not
    beyond (bisection; the tests read a pooled count whose rate and bound grow with it)."""
    if not passes(0):
        return -1
    lo, hi = 0, n + 1  # passes(lo); hi is past the last k that passes
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if passes(mid) else (lo, mid)
    return lo


def logit(p: float) -> float:
    return math.log(p / (1 - p))


def expit(x):
    return 1 / (1 + np.exp(-x))


def empirical_logit(k: int, n: int) -> tuple[float, float]:
    """(log-odds, its sampling variance) of k falls in n episodes, with the ½ correction that
    keeps 0 and n finite."""
    return math.log((k + 0.5) / (n - k + 0.5)), 1 / (k + 0.5) + 1 / (n - k + 0.5)


def chi2_ppf(q: float, df: int) -> float:
    """x with P(χ²_df ≤ x) = q (bisection on fall_blocks.chi2_sf)."""
    sf = _blocks().chi2_sf
    lo, hi = 0.0, 10.0 * df + 100.0
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if 1 - sf(mid, df) < q else (lo, mid)
    return (lo + hi) / 2


def beta_inc(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta I_x(a, b) (its continued fraction, Numerical Recipes
    §6.4)."""
    if x <= 0 or x >= 1:
        return float(x >= 1)
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
                     + a * math.log(x) + b * math.log(1 - x))
    if x > (a + 1) / (a + b + 2):
        return 1 - beta_inc(b, a, 1 - x)
    c, d = 1.0, 1 - (a + b) * x / (a + 1)
    d = 1 / (d if abs(d) > 1e-300 else 1e-300)
    h = d
    for m in range(1, 1000):
        for num in (m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
                    -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))):
            d = 1 + num * d
            d = 1 / (d if abs(d) > 1e-300 else 1e-300)
            c = 1 + num / c
            c = c if abs(c) > 1e-300 else 1e-300
            h *= d * c
        if abs(d * c - 1) < 1e-15:
            break
    return front * h / a


def variance_ratio(new: dict, old: dict) -> tuple[float, float]:
    """(F, two-sided p) of the two spreads' pooled log-odds variances (their σ² plus sampling
    variance), F = new / old on (df_new, df_old) degrees of freedom."""
    f = (new["sigma"] ** 2 + new["binomial"]) / (old["sigma"] ** 2 + old["binomial"])
    d1, d2 = new["df"], old["df"]
    below = beta_inc(d1 / 2, d2 / 2, d1 * f / (d1 * f + d2))  # P(F ≤ f)
    return f, min(1.0, 2 * min(below, 1 - below))


def falls(m: dict) -> tuple[int, int]:
    """(falls, episodes) of a judged seed's blocks, pooled."""
    return sum(b["falls"] for b in m["blocks"]), sum(b["episodes"] for b in m["blocks"])


def own_seeds(results: dict, case: str) -> dict[int, dict]:
    """Seed -> measurement of a case's own setting, its seeds trained mended
    (robust.setting_seeds)."""
    return {s: m for s, (_, _, m) in _robust().setting_seeds(results, case).items()}


def settings(results: dict) -> list[tuple[str, str, dict[int, dict]]]:
    """(case, label, seed -> measurement) of every setting with a seed judged from rest and
    trained mended: each case's own setting and its candidates, as in the block ``robust``."""
    robust = _robust()
    out = []
    for case in robust.SETTINGS:
        own = own_seeds(results, case)
        prefix = "" if case == "ferl_varied" else "ferl_fixed "
        if own:
            out.append((case, f"{prefix}{robust.SETTINGS[case][0].split(',')[0]}", own))
        for c, name in robust.CANDIDATES.items():
            seeds = {s: m for s, m in robust._seeds(
                results, robust.candidate_names(c, case)).items() if m.get("trained_mended")}
            if seeds:
                out.append((case, f"{prefix}{c}: {name}", seeds))
    return out


def before_mend() -> list[list[tuple[int, int]]]:
    """Each case's own setting's seeds trained before the mend (the drifting quaternion), as
    the block ``robust`` shows them: the replaced files' falls from rest (their
    fall_blocks.json results, kept by analysis/ship_run.py in docs/figures/replaced.json)."""
    robust = _robust()
    before = checkout_script("analysis/evaluation_table.py").replaced_results()
    groups = []
    for case in robust.SETTINGS:
        g = []
        for s in robust.NAMED_SEEDS:
            name = robust.setting_name(case, s)
            for r in before.get(name, {}).values():
                old = r["caches"].get("fall_blocks.json", {}).get(name)
                if old and "blocks" in old:
                    g.append(falls(old))
        if g:
            groups.append(g)
    return groups


def spread(groups: list[list[tuple[int, int]]]) -> dict:
    """σ, the seed effect's standard deviation on the log-odds scale, from groups of seeds'
    (falls, episodes), each group one setting: the pooled within-group variance of the
    empirical log-odds (df = Σ (seeds − 1) over groups of ≥ 2 seeds) less the seeds' mean
    sampling variance, with the 95 % interval of the variance (χ²_df), each clipped at 0."""
    ss, df, vs = 0.0, 0, []
    for g in groups:
        if len(g) < 2:
            continue
        ls = [empirical_logit(k, n) for k, n in g]
        mean = sum(x for x, _ in ls) / len(ls)
        ss += sum((x - mean) ** 2 for x, _ in ls)
        df += len(ls) - 1
        vs += [v for _, v in ls]
    if df == 0:
        raise ValueError("no setting judged on two seeds or more: no seed spread to estimate")
    s2, vbar = ss / df, sum(vs) / len(vs)

    def sd(var):
        return math.sqrt(max(0.0, var - vbar))

    return {"sigma": sd(s2), "binomial": vbar, "low": sd(df * s2 / chi2_ppf(0.975, df)),
            "high": sd(df * s2 / chi2_ppf(0.025, df)), "df": df, "settings":
            sum(len(g) >= 2 for g in groups), "seeds": sum(len(g) for g in groups if len(g) >= 2)}


@functools.cache
def _log_choose(n: int) -> np.ndarray:
    """log C(n, k), k = 0 … n (read-only: shared by every call for that n)."""
    out = np.array([math.lgamma(n + 1) - math.lgamma(k + 1) - math.lgamma(n - k + 1)
                    for k in range(n + 1)])
    out.flags.writeable = False
    return out


def seed_pmf(n: int, mean_logit: float, sd: float) -> np.ndarray:
    """P(k falls in n episodes), k = 0 … n, for a seed whose log-odds is normal (mean, sd):
    the binomial mixed over the seed effect (Gauss–Hermite)."""
    k = np.arange(n + 1)
    log_choose = _log_choose(n)
    x = mean_logit + sd * _NODES[:, None]
    # log p = −log(1 + e^−x), log(1 − p) = −log(1 + e^x): no overflow at extreme log-odds
    log_pmf = log_choose - k * np.logaddexp(0, -x) - (n - k) * np.logaddexp(0, x)
    return _WEIGHTS @ np.exp(log_pmf)


def chance_at_most(most: int, n: int, mean_logit: float, sd: float) -> float:
    """P(a seed falls in ≤ most of n episodes) for a seed log-odds normal (mean, sd)."""
    return float(seed_pmf(n, mean_logit, sd)[: most + 1].sum()) if most >= 0 else 0.0


def _measured(k: int, n: int) -> dict:
    """k falls in n episodes as a measurement robust's tests read (their pooled count): two
    blocks, as the pooling's agreement test needs more than one."""
    return {"blocks": [{"falls": k // 2, "episodes": n // 2},
                       {"falls": k - k // 2, "episodes": n - n // 2}]}


def goal_most(n: int = EPISODES) -> int:
    """The most falls in n episodes that meet the goal's rate (robust.meets_rate)."""
    return _last(lambda k: _robust().meets_rate(_measured(k, n)), n)


def pool_most(peer: dict, n: int) -> int:
    """The most pooled falls in n episodes that pass the rule's falls test against `peer`
    (robust.falls_lower; −1 where none does)."""
    return _last(lambda k: _robust().falls_lower(_measured(k, n), peer), n)


def pooled_pmf(n: int, mean_logit: float, sd: float, seeds: int) -> np.ndarray:
    """P(k falls pooled over `seeds` seeds of n episodes each), each seed's log-odds normal
    (mean, sd) on its own: the seeds' distributions convolved."""
    one = seed_pmf(n, mean_logit, sd)
    total = one
    for _ in range(seeds - 1):
        total = np.convolve(total, one)
    return total


def chance_kept(peer: dict, mean_logit: float, sd: float, seeds: int = 2,
                n: int = EPISODES) -> float:
    """P(`seeds` seeds of a candidate, each log-odds normal (mean, sd), pooled pass the falls
    test against the measured `peer`): their pooled falls at most pool_most."""
    most = pool_most(peer, seeds * n)
    return float(pooled_pmf(n, mean_logit, sd, seeds)[: most + 1].sum()) if most >= 0 else 0.0


@functools.cache
def _most_against(n: int) -> tuple[int, ...]:
    """pool_most(a peer of k falls in n episodes, n) for k = 0 … n: it never falls as k grows,
    so one sweep finds them all."""
    robust, out, most = _robust(), [], -1
    for k in range(n + 1):
        peer = _measured(k, n)
        while most < n and robust.falls_lower(_measured(most + 1, n), peer):
            most += 1
        out.append(most)
    return tuple(out)


def chance_kept_design(mean_logit: float, sd: float, odds_ratio: float, seeds: int,
                       n: int = EPISODES) -> float:
    """P(the falls test passes) for a screening of `seeds` seeds a side, before any is
    trained: the peers `seeds` draws of the setting (log-odds normal (mean, sd)), the
    candidate's centred log(odds_ratio) from the setting's."""
    peer = pooled_pmf(n, mean_logit, sd, seeds)
    cand = np.cumsum(pooled_pmf(n, mean_logit + math.log(odds_ratio), sd, seeds))
    most = np.array(_most_against(seeds * n))
    passes = most >= 0
    return float((peer[passes] * cand[most[passes]]).sum())


def seeds_needed(odds_ratio: float, sd: float, binomial: float, z_alpha: float = 1.959964,
                 z_power: float = 0.841621) -> int:
    """Seeds a side that a two-sample test of the seeds' log-odds (normal, each seed's variance
    sd² plus its sampling variance `binomial`) needs to find an odds ratio: two-sided 5 %,
    power 80 % by default."""
    return math.ceil(2 * (z_alpha + z_power) ** 2 * (sd ** 2 + binomial)
                     / math.log(odds_ratio) ** 2)


def median_logit(seeds: dict[int, dict]) -> float:
    return float(np.mean([empirical_logit(*falls(m))[0] for m in seeds.values()]))


def training_lengths(results: dict) -> dict[str, list[tuple[str, float, float]]]:
    """Case -> (run, its mean training episode length over its last TRAINING_TAIL steps, its
    falls from rest) for each judged run trained mended with the paper's 1,000-step episodes
    in the 0.01-s plant (its shipped config says; long episodes and other plants aside)."""
    import csv

    from ferl_drake.training.config import load_config

    policies = ROOT / "models" / "policies"
    key_of = {id(v): k for k, v in results.items()}  # settings() hands out the cache's entries
    out: dict[str, list[tuple[str, float, float]]] = {}
    for case, _, seeds in settings(results):
        for m in seeds.values():
            run = key_of[id(m)].removesuffix("_8M")  # a file not shipped yet: no config, skipped
            config, curves = policies / f"{run}.config.yaml", policies / f"{run}_curves.csv"
            if not (config.is_file() and curves.is_file()):
                continue
            c = load_config(config)
            if (c.env.max_episode_steps, c.env.plant_step, c.env.plant_steps) != (1000, 0.01, ()):
                continue
            with open(curves) as f:
                rows = list(csv.DictReader(f))
            end = float(rows[-1]["timesteps"])
            tail = [float(r["ep_len_mean"]) for r in rows
                    if float(r["timesteps"]) > end - TRAINING_TAIL]
            k, n = falls(m)
            out.setdefault(case, []).append((run, float(np.mean(tail)), k / n))
    return out


def open_screenings(results: dict) -> list[dict]:
    """Screenings that wait on one seed: the seed's policy, the most falls it may have for the
    screening to keep the candidate, and what the judged seed measured."""
    robust = _robust()
    out = []
    for case in robust.SETTINGS:
        peers = robust.setting_seeds(results, case)
        peer_ms = [m for s, (*_, m) in peers.items() if s < robust.SCREEN_SEEDS]
        if len(peer_ms) < robust.SCREEN_SEEDS:
            continue
        for c in robust.CANDIDATES:
            names = [robust.policy_name(c, s, case) for s in range(robust.SCREEN_SEEDS)]
            mine = robust._seeds(results, names)
            if len(mine) != robust.SCREEN_SEEDS - 1:
                continue
            kept, _ = robust.screening(results, case, c, peers)
            if kept is not None:
                continue  # settled whatever the missing seed gives
            most, n = robust.falls_to_keep(list(mine.values()), robust.pool(peer_ms))
            missing = next(name for s, name in enumerate(names) if s not in mine)
            out.append({"case": case, "candidate": c, "policy": missing, "most": most, "n": n,
                        "measured": [list(falls(m)) for m in mine.values()]})
    return out


def predict(screening: dict, sigma: dict) -> dict:
    """The chance that the missing seed falls within what its screening allows: its log-odds
    normal around the measured seeds' mean (the setting's rate unknown beyond them), with
    variance σ² (1 + 1/m) plus the measured seeds' sampling variance over m², at σ and at its
    interval's ends."""
    ls = [empirical_logit(k, n) for k, n in screening["measured"]]
    m = len(ls)
    mean, var = sum(x for x, _ in ls) / m, sum(v for _, v in ls) / m ** 2

    def at(s):
        return chance_at_most(screening["most"], screening["n"], mean,
                              math.sqrt(s ** 2 * (1 + 1 / m) + var))

    chances = [at(sigma["low"]), at(sigma["high"])]
    return {**screening, "chance": at(sigma["sigma"]), "chance_low": min(chances),
            "chance_high": max(chances), "sigma": sigma["sigma"], "df": sigma["df"]}


def update_predictions(cache: dict, results: dict, sigma: dict, today: str) -> dict:
    """The cache with a prediction for each open screening that has none yet; a prediction
    made is never changed (it was written before its seed's judge)."""
    made = dict(cache.get("predictions", {}))
    for s in open_screenings(results):
        if s["policy"] not in made:
            made[s["policy"]] = {**predict(s, sigma), "made": today}
    return {**cache, "predictions": made}


def _pct(p: float) -> str:
    return f"{100 * p:.0f} %" if p >= 0.01 or p == 0 else f"{100 * p:.1f} %"


def table(cache: dict, results: dict | None = None) -> str:
    """The block: settings on several seeds, σ, what the goal asks, what the screening can
    see, and the frozen predictions with their outcomes."""
    robust = _robust()
    if results is None:
        results = json.loads(robust.CACHE.read_text())
    groups = settings(results)
    sigma = spread([[falls(m) for m in seeds.values()] for _, _, seeds in groups])
    s, lo, hi = sigma["sigma"], sigma["low"], sigma["high"]
    fb, most = _blocks(), goal_most()
    lines = ["| setting | seeds' falls from rest (of 300 each) | seeds agree (χ², p) | median seed "
             "| one seed meets the goal's rate | three seeds all do |", "|---|---|---|---|---|---|"]
    for case, label, seeds in groups:
        if len(seeds) < 2:
            continue
        ks = [falls(m) for m in seeds.values()]
        chi2, df, p = fb.homogeneity([k for k, _ in ks], [n for _, n in ks])
        mid = median_logit(seeds)
        one = chance_at_most(most, EPISODES, mid, s)
        lines.append(f"| {label} | {', '.join(f's{i} {k}' for i, (k, _) in zip(seeds, ks))} | "
                     f"χ² {chi2:.0f}, p {p:.1g} | {_pct(float(expit(mid)))} | {_pct(one)} | "
                     f"{_pct(one ** 3)} |")
    lines += ["", f"σ, the seed effect on the log-odds of falling: **{s:.2f}** (95 % interval "
              f"{lo:.2f}–{hi:.2f}; {sigma['seeds']} seeds of {sigma['settings']} settings, "
              f"df {sigma['df']}): one standard deviation multiplies a seed's odds of falling "
              f"by {math.exp(s):.1f}. The goal's rate from rest is ≤ {most} falls in "
              f"{EPISODES} episodes."]
    old = before_mend()
    own = [[falls(m) for m in own_seeds(results, case).values()] for case in robust.SETTINGS]
    if sum(len(g) >= 2 for g in old) and sum(len(g) >= 2 for g in own):
        o, n = spread(old), spread(own)
        ratio, ratio_p = variance_ratio(n, o)
        lines[-1] += (f" The cases' own settings alone: trained mended, σ {n['sigma']:.2f} "
                      f"({n['low']:.2f}–{n['high']:.2f}, df {n['df']}); trained before the "
                      f"mend (the drifting quaternion; their seeds' falls "
                      f"{'; '.join(', '.join(str(k) for k, _ in g) for g in old)} of 300), "
                      f"σ {o['sigma']:.2f} ({o['low']:.2f}–{o['high']:.2f}, df {o['df']}); "
                      f"the variances' ratio F {ratio:.0f}, two-sided p {ratio_p:.2g}.")
    lines += ["",
              "| the setting's median seed falls in | one seed meets the goal's rate | three "
              "seeds all do |", "|---|---|---|"]
    for med in MEDIANS:
        ones = [chance_at_most(most, EPISODES, logit(med), x) for x in (s, lo, hi)]
        lines.append(f"| {_pct(med)} | {_pct(ones[0])} ({_pct(min(ones[1:]))}–"
                     f"{_pct(max(ones[1:]))}) | {_pct(ones[0] ** 3)} ({_pct(min(ones[1:]) ** 3)}"
                     f"–{_pct(max(ones[1:]) ** 3)}) |")
    a, b = logit(1e-4), logit(0.5)  # the median whose three seeds all meet it half the time
    for _ in range(60):
        mid = (a + b) / 2
        a, b = (mid, b) if chance_at_most(most, EPISODES, mid, s) ** 3 > 0.5 else (a, mid)
    lines += ["", f"Three seeds all meet the goal's rate half the time when the median seed "
              f"falls in {_pct(float(expit(a)))} of the episodes (at σ {s:.2f}).", "",
              "| case: the setting's median, its screening peers pooled | a candidate's median "
              "against its setting's (odds ratio) | passes the falls test on 2 seeds |",
              "|---|---|---|"]
    for case in robust.SETTINGS:
        own = own_seeds(results, case)
        peers = [m for k, m in own.items() if k < robust.SCREEN_SEEDS]
        if len(peers) < robust.SCREEN_SEEDS:
            continue
        peer = robust.pool(peers)
        mid = median_logit(own)
        k, n = (sum(falls(m)[i] for m in peers) for i in (0, 1))
        for r in ODDS_RATIOS:
            ch = [chance_kept(peer, mid + math.log(r), x) for x in (s, lo, hi)]
            lines.append(f"| {case}: {_pct(float(expit(mid)))}, {k} of {n} | {r:g} | "
                         f"{_pct(ch[0])} ({_pct(min(ch[1:]))}–{_pct(max(ch[1:]))}) |")
    lines += ["", "A screening of m seeds a side, planned before any of them is trained (the "
              "peers fresh seeds too), at each case's setting's median: the chance that the "
              "falls test passes, for a candidate's median odds of falling against the "
              "setting's (at σ; its interval's ends in parentheses).", "",
              "| case, seeds a side | " + " | ".join(f"odds ratio {r:g}" for r in DESIGN_ODDS)
              + " |", "|---|" + "---|" * len(DESIGN_ODDS)]
    for case in robust.SETTINGS:
        own = own_seeds(results, case)
        if len(own) < 2:
            continue
        mid = median_logit(own)
        for seeds in DESIGN_SEEDS:
            cells = []
            for r in DESIGN_ODDS:
                ch = [chance_kept_design(mid, x, r, seeds) for x in (s, lo, hi)]
                cells.append(f"{_pct(ch[0])} ({_pct(min(ch[1:]))}–{_pct(max(ch[1:]))})")
            lines.append(f"| {case}, {seeds} | " + " | ".join(cells) + " |")
    lengths = training_lengths(results)
    if lengths:
        test = checkout_script("analysis/gait_dynamics.py").spearman_test
        parts = []
        for case, rows in lengths.items():
            if len(rows) >= 3:
                rho, p, _ = test([x for _, x, _ in rows], [y for _, _, y in rows])
                parts.append(f"{case} ρ {rho:+.2f} (p {p:.2f}, {len(rows)} runs)")
        lines += ["", "Training does not show a seed's falls: Spearman's ρ between a run's mean "
                  f"training episode length over its last {TRAINING_TAIL / 1e6:g} M steps "
                  "(stochastic actions; its config's starts and randomization) and its falls "
                  "from rest, two-sided permutation p: " + "; ".join(parts) + "."]
    var = sigma["binomial"]
    lines += ["", "A test with the seed as its unit (the seeds' log-odds, normal, two-sided 5 %, "
              "power 80 %) needs, seeds a side: " + "; ".join(
                  f"odds ratio {r:g}: {seeds_needed(r, s, var)} ({seeds_needed(r, lo, var)}–"
                  f"{seeds_needed(r, hi, var)})" for r in DESIGN_ODDS[1:]) + "."]
    made = cache.get("predictions", {})
    if made:
        lines += ["", "| open screening (made) | its missing seed | keeps it with ≤ | chance "
                  "(at σ's interval) | judged |", "|---|---|---|---|---|"]
        for name, p in sorted(made.items(), key=lambda x: (x[1]["made"], x[0])):
            m = results.get(name, {})
            outcome = "not yet"
            if "blocks" in m:
                k, n = falls(m)
                outcome = f"{k} of {n}: {'within' if k <= p['most'] else 'above'}"
            lines.append(f"| {p['case']} {p['candidate']} ({p['made']}, σ {p['sigma']:.2f}) | "
                         f"{name} | {p['most']} of {p['n']} | {_pct(p['chance'])} "
                         f"({_pct(p['chance_low'])}–{_pct(p['chance_high'])}) | {outcome} |")
    return "\n".join(lines)


def figure(results: dict, path: Path) -> None:
    """Each setting's seeds' falls from rest (Wilson 95 %), one column a setting, on a
    log-odds axis; the goal's rate shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ferl_drake import atomic
    from ferl_drake.evaluation.evaluate import wilson

    groups = settings(results)
    fig, ax = plt.subplots(figsize=(9.0, 4.2))
    colours = {"ferl_varied": "tab:red", "ferl_fixed": "tab:blue"}
    for x, (case, label, seeds) in enumerate(groups):
        for s, m in seeds.items():
            k, n = falls(m)
            lo, hi = wilson(k, n)
            p = min(max(k / n, 1e-3), 1 - 1e-3)
            y, ylo, yhi = (logit(min(max(v, 1e-3), 1 - 1e-3)) for v in (p, lo, hi))
            ax.errorbar(x + 0.12 * (s - 1), y, yerr=[[y - ylo], [yhi - y]], marker="os^v"[s % 4],
                        color=colours[case], capsize=2, ms=5, alpha=0.85)
    ax.axhspan(logit(1e-3), logit(_robust().GOAL_RATE), color="tab:green", alpha=0.12,
               label="the goal's rate (≤ 2 %)")
    ticks = (0.002, 0.01, 0.02, 0.05, 0.1, 0.25, 0.5, 0.75, 0.9)
    ax.set_yticks([logit(t) for t in ticks], [f"{100 * t:g}" for t in ticks])
    ax.set_xticks(range(len(groups)), [label for _, label, _ in groups], rotation=60,
                  ha="right", fontsize=7)
    ax.set_ylabel("falls from rest (%, log-odds axis)")
    ax.set_title("Each setting's training seeds (o s0, □ s1, △ s2; red the runner, blue "
                 "ferl_fixed)", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    with atomic.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.figures import write_doc_blocks

    results = json.loads(_robust().CACHE.read_text())
    groups = settings(results)
    sigma = spread([[falls(m) for m in seeds.values()] for _, _, seeds in groups])
    old = json.loads(CACHE.read_text()) if CACHE.is_file() else {}
    cache = update_predictions(old, results, sigma, datetime.date.today().isoformat())
    if cache != old:
        atomic.write_text(CACHE, json.dumps(cache, indent=1) + "\n")
    block = table(cache, results)
    write_doc_blocks(DOC, {"seed-spread": block})
    figure(results, FIGURE)
    print(block)


if __name__ == "__main__":
    main()
