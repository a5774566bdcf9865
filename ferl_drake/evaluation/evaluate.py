"""Deterministic evaluation of a policy file: falls, speed, gait class per episode, with intervals.

    ferl evaluate ferl_varied_v2_ds0_s2_8M --episodes 50
    ferl evaluate models/policies/ferl_varied_v2_ds0_s2_8M.pt --variant sap --json -

The protocol (docs/evaluation.md#protocol-written-before-the-run): ≥ 50 deterministic
episodes from the env's noisy starts on seeds disjoint from training (training seeds its 16
envs 0–15, resumes offset them by the step count ≥ 409,600; evaluation starts at 10,000); the
fall rate with its Wilson 95 % interval; the mean speed (over whole episodes, and steady:
after the first 2 s of the start from rest, the speed the paper's velocity plots reach) and
return with bootstrap 95 % intervals; the gait class of every episode (before its fall, if it
fell) by the gait analysis' own classifier; the T_step distribution. Sim-to-sim variants
(another contact approximation, plant step, friction, torso mass) evaluate the same policy in
a changed plant.
"""

from __future__ import annotations

import collections
import dataclasses
import itertools
import math
import sys
from pathlib import Path

import numpy as np

from ferl_drake.control.policy import PolicyFile
from ferl_drake.env import CONTROL_PERIOD
from ferl_drake.evaluation.episodes import run_episodes
from ferl_drake.gait.metrics import debounce, gait_metrics, touchdowns
from ferl_drake.model import FOOT_BODIES, PlantOptions

EVAL_SEED = 10_000  # far from the training seeds (0–15, and ≥ 409,600 after resumes)
SKIP = 0.5  # s of start transient left out of the gait class
STEADY_AFTER = 2.0  # s: the acceleration from rest is over (as `make demo`'s "after 2 s")
STEADY_MIN = 0.5  # s: an episode counts for the steady speed when it lasts this long past it


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n (95 % for z = 1.96)."""
    if n <= 0:
        return (float("nan"), float("nan"))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def bootstrap_mean(x, resamples: int = 2000, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap 95 % interval of the mean."""
    x = np.asarray(x, float)
    if len(x) < 2:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, len(x), (resamples, len(x)))].mean(axis=1)
    return (float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5)))


@dataclasses.dataclass
class Evaluation:
    episodes: int
    seed: int  # of the first episode; episode i uses seed + i
    mean_return: float
    return_ci: tuple[float, float]
    std_return: float
    mean_length: float
    mean_vx: float  # mean of the episodes' mean forward speeds, m/s
    vx_ci: tuple[float, float]
    # mean of the episodes' mean forward speeds after STEADY_AFTER (those that last ≥
    # STEADY_AFTER + STEADY_MIN s; NaN if none), its bootstrap 95 %, and how many counted
    steady_vx: float
    steady_vx_ci: tuple[float, float]
    steady_episodes: int
    fall_rate: float  # fraction of episodes that terminated (fell)
    fall_ci: tuple[float, float]  # Wilson 95 %
    gait_share: dict  # class → fraction of episodes (the class before the fall, if any)
    touchdowns_per_s: tuple[float, float]  # left, right foot touchdowns per second
    alternation: float  # fraction of touchdowns whose previous touchdown was the other foot
    # mean over episodes of gait_metrics' touchdowns per foot per stride (1: walk or run; 2 or
    # more: the stance foot lands again within its stance); NaN where no stride was found
    touchdowns_per_stride: float
    mean_t_step: float
    t_step_percentiles: tuple[float, ...]  # 5, 25, 50, 75, 95 % of every step's T_step
    variant: dict = dataclasses.field(default_factory=dict)  # sim-to-sim changes, if any
    fall_times: tuple[float, ...] = ()  # s into the episode of each fall, in episode order
    plant: dict = dataclasses.field(default_factory=dict)  # the PlantOptions it ran in
    # episodes cut short by a simulation error (the env's info["sim_error"]): neither a fall
    # nor a finished episode; a policy with any is reported as not evaluable
    sim_errors: int = 0
    seconds: float = 10.0  # each episode's length (a fall ends it early); the protocol's 10

    def to_dict(self):
        return dataclasses.asdict(self)

    @property
    def main_gait(self) -> str:
        return max(self.gait_share, key=self.gait_share.get) if self.gait_share else "none"


def _episodes(pf: PolicyFile, seeds, plant_options, domain, steps: int,
              on_record=None) -> tuple[list, dict]:
    """The deterministic episodes of `seeds` in one env, one record each (what `evaluate`
    summarizes; `on_record(record)` after each), and the plant options the env ran with.
    Episodes carry nothing between them, so records from several processes are the records
    of one loop."""
    records, series, used = [], {}, {}
    k_steady = int(round(STEADY_AFTER / CONTROL_PERIOD))

    def on_reset(env, obs, info):
        series.update(contact=[], vx=[], foot_x=[], body_x=[], t_step=[], total=0.0)
        if not used:
            used["plant_options"] = env.fd.plant_options
            used["feet"] = [env.fd.plant.GetBodyByName(n) for n in FOOT_BODIES]

    def on_step(env, obs, r, info):
        plant, pc = env.fd.plant, env.plant_context
        series["total"] += r
        series["contact"].append((info["left_contact"], info["right_contact"]))
        series["vx"].append(info["vx"])
        series["t_step"].append(info["t_step"])
        series["foot_x"].append([plant.EvalBodyPoseInWorld(pc, f).translation()[0]
                                 for f in used["feet"]])
        series["body_x"].append(plant.GetPositions(pc)[4])

    for e in run_episodes(pf, seeds, on_step=on_step, on_reset=on_reset,
                          plant_options=plant_options, domain=domain, max_episode_steps=steps):
        n, term = e.steps, e.terminated
        contact = np.array(series["contact"], dtype=bool)
        vx = series["vx"]
        # The gait analysis' touchdowns: contact chatter (≤ 20 ms) is not a step.
        td = touchdowns(debounce(contact, CONTROL_PERIOD))
        order = [f for _, f in sorted([(i, 0) for i in td[0]] + [(i, 1) for i in td[1]])]
        k = min(int(SKIP / CONTROL_PERIOD), max(0, n - 20))
        m = gait_metrics(contact[k:], CONTROL_PERIOD, np.array(vx[k:]),
                         np.array(series["foot_x"][k:]), fell=bool(term),
                         body_x=np.array(series["body_x"][k:]))
        steady = n * CONTROL_PERIOD >= STEADY_AFTER + STEADY_MIN - 1e-9
        records.append({
            "steps": n, "fell": bool(term), "sim_error": e.sim_error is not None,
            "touchdowns": [len(x) for x in td],
            "alternations": [a != b for a, b in zip(order, order[1:])],
            "gait": m.gait_before_fall, "per_stride": m.touchdowns_per_stride,
            "return": series["total"], "mean_vx": float(np.mean(vx)),
            "steady_vx": float(np.mean(vx[k_steady:])) if steady else None,
            "t_step": list(series["t_step"])})
        if on_record is not None:
            on_record(records[-1])
    return records, dataclasses.asdict(used["plant_options"])


def evaluate(policy: str | Path | PolicyFile, episodes: int = 50, seed: int = EVAL_SEED,
             case: str | None = None, plant_options: PlantOptions | None = None,
             domain=None, variant: dict | None = None, on_episode=None,
             seconds: float = 10.0, workers: int = 1) -> Evaluation:
    """`episodes` deterministic episodes of `seconds` each (a fall ends one early) of the policy
    in the env it was trained in (its case and action scale), in the plant `plant_options`
    describes (None: the policy's own) and the `domain` given.

    :param on_episode: ``on_episode(i, fell)`` after each episode (progress; with workers, in
        the order they finish)
    :param workers: processes the episodes are shared among (1: this one); the result is the
        same whatever the number
    """
    if not (isinstance(episodes, int) and episodes >= 1):
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if isinstance(seconds, bool) or not (isinstance(seconds, (int, float))
                                         and math.isfinite(seconds) and seconds >= 0.01):
        raise ValueError(f"seconds must be >= 0.01, got {seconds!r}")
    if isinstance(workers, bool) or not (isinstance(workers, int) and 1 <= workers <= 256):
        raise ValueError(f"workers must be a whole number from 1 to 256, got {workers!r}")
    pf = policy if isinstance(policy, PolicyFile) else PolicyFile.load(policy)
    if case is not None and case != pf.default_case:
        raise ValueError(f"the policy was trained for case {pf.default_case!r}, not {case!r}")
    steps = max(1, int(round(seconds / CONTROL_PERIOD)))
    seeds = list(range(seed, seed + episodes))
    if workers == 1:
        finished = itertools.count()
        records, plant = _episodes(pf, seeds, plant_options, domain, steps,
                                   None if on_episode is None else
                                   lambda r: on_episode(next(finished), r["fell"]))
    else:
        import concurrent.futures
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")  # Drake's threads do not survive a fork
        records: list = [None] * episodes
        with concurrent.futures.ProcessPoolExecutor(min(workers, episodes), ctx) as pool:
            jobs = {pool.submit(_episodes, pf, [s], plant_options, domain, steps): i
                    for i, s in enumerate(seeds)}
            for k, job in enumerate(concurrent.futures.as_completed(jobs)):
                (r,), plant = job.result()
                records[jobs[job]] = r
                if on_episode is not None:
                    on_episode(k, r["fell"])
    return _summary(records, seed, seconds, variant, plant)


def _summary(records: list[dict], seed: int, seconds: float, variant, plant: dict
             ) -> Evaluation:
    episodes = len(records)
    fall_times = [round(r["steps"] * CONTROL_PERIOD, 6) for r in records if r["fell"]]
    returns = [r["return"] for r in records]
    mean_vx = [r["mean_vx"] for r in records]
    steady_vx = [r["steady_vx"] for r in records if r["steady_vx"] is not None]
    per_stride = [r["per_stride"] for r in records]
    alternations = [a for r in records for a in r["alternations"]]
    t_steps = [t for r in records for t in r["t_step"]]
    touch = np.sum([r["touchdowns"] for r in records], axis=0)
    duration = 0.0
    for r in records:  # summed as the one loop did, so the figures are its to the last bit
        duration += r["steps"] * CONTROL_PERIOD
    gaits = collections.Counter(r["gait"] for r in records)
    return Evaluation(
        episodes=episodes, seed=seed, mean_return=float(np.mean(returns)),
        return_ci=bootstrap_mean(returns), std_return=float(np.std(returns)),
        mean_length=float(np.mean([r["steps"] for r in records])),
        mean_vx=float(np.mean(mean_vx)),
        vx_ci=bootstrap_mean(mean_vx), fall_rate=len(fall_times) / episodes,
        steady_vx=float(np.mean(steady_vx)) if steady_vx else float("nan"),
        steady_vx_ci=bootstrap_mean(steady_vx),
        steady_episodes=len(steady_vx),
        fall_ci=wilson(len(fall_times), episodes),
        gait_share={g: c / episodes for g, c in gaits.most_common()},
        touchdowns_per_s=tuple(float(x) for x in touch / duration),
        alternation=float(np.mean(alternations)) if alternations else float("nan"),
        touchdowns_per_stride=float(np.nanmean(per_stride))
        if np.any(np.isfinite(per_stride)) else float("nan"),
        mean_t_step=float(np.mean(t_steps)),
        t_step_percentiles=tuple(float(x) for x in np.percentile(t_steps, [5, 25, 50, 75, 95])),
        variant=dict(variant or {}), fall_times=tuple(fall_times),
        plant=plant, sim_errors=sum(r["sim_error"] for r in records),
        seconds=float(seconds))


# -- sim-to-sim variants ---------------------------------------------------------------------
SIM_TO_SIM = {  # name → (PlantOptions changes, DomainOptions mapping)
    "nominal (lagged, 0.01 s)": ({}, None),
    "sap": ({"discrete_contact_approximation": "sap"}, None),
    "similar": ({"discrete_contact_approximation": "similar"}, None),
    "0.005 s plant step": ({"time_step": 0.005}, None),
    "friction ×0.6": ({"effective_friction": 0.6}, None),
    "friction ×1.5": ({"effective_friction": 1.5}, None),
    "torso mass −10 %": ({}, {"torso_mass_scale": 0.9}),
    "torso mass +10 %": ({}, {"torso_mass_scale": 1.1}),
}


# Plain names for the command line (the SIM_TO_SIM keys are the tables' headings).
VARIANT_SLUGS = {"nominal": "nominal (lagged, 0.01 s)", "sap": "sap", "similar": "similar",
                 "step-0.005": "0.005 s plant step", "friction-0.6": "friction ×0.6",
                 "friction-1.5": "friction ×1.5", "torso-mass-0.9": "torso mass −10 %",
                 "torso-mass-1.1": "torso mass +10 %"}


def evaluate_variant(policy, name: str, episodes: int = 50, seed: int = EVAL_SEED,
                     base: PlantOptions | None = None, on_episode=None, seconds: float = 10.0,
                     workers: int = 1):
    """One sim-to-sim variant of SIM_TO_SIM (the 0.01 s control period is always kept),
    applied to ``base`` (None: the plant the policy was trained in)."""
    name = VARIANT_SLUGS.get(name, name)
    if name not in SIM_TO_SIM:
        raise ValueError(f"unknown variant {name!r}; known: {list(VARIANT_SLUGS)}")
    plant_changes, domain = SIM_TO_SIM[name]
    pf = policy if isinstance(policy, PolicyFile) else PolicyFile.load(policy)
    base = base if base is not None else pf.plant_options
    return evaluate(pf, episodes, seed, plant_options=dataclasses.replace(base, **plant_changes),
                    on_episode=on_episode, seconds=seconds, workers=workers,
                    domain=domain, variant={"name": name, **plant_changes, "domain": domain})


def summary_line(ev: Evaluation) -> str:
    lo, hi = ev.fall_ci
    vlo, vhi = ev.vx_ci
    gaits = ", ".join(f"{g} {s:.0%}" for g, s in ev.gait_share.items())
    slo, shi = ev.steady_vx_ci
    when = f" (at {', '.join(f'{t:.1f}' for t in sorted(ev.fall_times))} s)" \
        if 0 < len(ev.fall_times) <= 10 else ""
    return (f"{ev.episodes} episodes of {ev.seconds:g} s: falls {ev.fall_rate:.0%} "
            f"[{lo:.0%}, {hi:.0%}]{when}, speed "
            f"{ev.mean_vx:.2f} m/s [{vlo:.2f}, {vhi:.2f}], after {STEADY_AFTER:.0f} s "
            f"{ev.steady_vx:.2f} m/s [{slo:.2f}, {shi:.2f}] ({ev.steady_episodes} episodes), "
            f"return {ev.mean_return:.0f}, "
            f"gait {gaits}, {ev.touchdowns_per_stride:.2f} touchdowns per foot per stride, "
            f"T_step median {ev.t_step_percentiles[2] * 1e3:.0f} ms")


def summary_table(ev: Evaluation, name: str = "") -> str:
    """The evaluation as a readable two-column table (plain text)."""
    def rng(lo, hi, f="{:.2f}"):
        return f"{f.format(lo)}–{f.format(hi)}"

    def speed(v, ci, n=None):
        if not math.isfinite(v):
            return "— (no episode lasted long enough)"
        return f"{v:.2f} m/s (95 % CI {rng(*ci)})" + (f", {n} episodes" if n is not None else "")

    p = ev.t_step_percentiles
    rows = [
        ("policy", name or "—"),
        ("episodes", f"{ev.episodes} (seeds {ev.seed}–{ev.seed + ev.episodes - 1})"),
        ("falls", f"{ev.fall_rate:.0%} (Wilson 95 % {ev.fall_ci[0]:.0%}–{ev.fall_ci[1]:.0%})"
         + (f", at {min(ev.fall_times):.1f}–{max(ev.fall_times):.1f} s" if ev.fall_times
            else "")),
        ("speed, whole episodes", speed(ev.mean_vx, ev.vx_ci)),
        (f"speed after {STEADY_AFTER:.0f} s", speed(ev.steady_vx, ev.steady_vx_ci,
                                                  ev.steady_episodes)),
        ("return", f"{ev.mean_return:,.0f} (95 % CI {rng(*ev.return_ci, '{:,.0f}')})"),
        ("gait classes", ", ".join(f"{g} {s:.0%}" for g, s in ev.gait_share.items())),
        ("touchdowns per foot per stride", f"{ev.touchdowns_per_stride:.2f}"
         if math.isfinite(ev.touchdowns_per_stride) else "—"),
        ("T_step median (5–95 %)", f"{p[2] * 1e3:.0f} ms ({p[0] * 1e3:.0f}–{p[4] * 1e3:.0f})"),
        ("physics", ("unit quaternion" if ev.plant.get("unit_quaternion", True)
                     else "drifting quaternion (as trained before the mend)")
         + f", plant step {ev.plant.get('time_step', 0.01):g} s, "
           f"{ev.plant.get('discrete_contact_approximation', 'lagged')} contact"),
    ]
    if ev.variant:
        rows.insert(2, ("variant", str(ev.variant.get("name"))))
    if ev.sim_errors:
        rows.append(("simulation errors", f"{ev.sim_errors} episodes ended on one: the "
                                          f"figures above do not describe the policy"))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)


def _progress(args):
    """The episodes' progress bar on stderr (None with --no-progress)."""
    if args.no_progress:
        return None
    from tqdm import tqdm

    return tqdm(total=args.episodes, unit="episode", desc="evaluating", file=sys.stderr,
                leave=False)


def _main_robot(pf: PolicyFile, args) -> dict:
    from ferl_drake.evaluation.robot import evaluate_robot, summary

    bar = _progress(args)
    try:
        ev = evaluate_robot(pf, args.episodes, args.seed, seconds=args.seconds,
                            on_episode=lambda i, fell: bar is not None and bar.update(1))
    finally:
        if bar is not None:
            bar.close()
    _report(ev, lambda: summary(ev, str(args.policy)), args)
    return ev


def _report(figures: dict, table, args) -> None:
    """The figures as strict JSON on stdout (--json -: an undefined figure, such as the
    interval of one episode's mean, is null), else the table, and --json FILE too."""
    from ferl_drake import atomic

    if args.json == "-":
        print(atomic.strict_json(figures))
        return
    print(table())
    if args.json:
        atomic.write_json(args.json, figures, strict=True)


def main(argv=None):
    from ferl_drake.cli import OneLineParser, _whole, positive_seconds

    ap = OneLineParser(prog="ferl evaluate", description=__doc__.splitlines()[0])
    ap.add_argument("policy", help="policy file (.pt), or a policy's name in the manifest "
                                   "(e.g. ferl_varied_v2_ds0_s2_8M)")
    ap.add_argument("--episodes", type=_whole("--episodes", 1), default=50,
                    help="deterministic episodes (default 50, the protocol's)")
    ap.add_argument("--seed", type=_whole("--seed", 0), default=EVAL_SEED,
                    help=f"seed of the first episode (default {EVAL_SEED}: not a training seed)")
    ap.add_argument("--seconds", type=positive_seconds("--seconds"), default=10.0,
                    help="each episode's length (default 10 s, the protocol's; a fall ends one "
                         "early)")
    ap.add_argument("--variant", choices=list(VARIANT_SLUGS), metavar="VARIANT",
                    help=f"a sim-to-sim variant: {', '.join(VARIANT_SLUGS)}")
    ap.add_argument("--json", metavar="FILE", help="also write the figures to FILE as JSON "
                                                   "('-': print them instead of the table)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--workers", type=_whole("--workers", 1), default=1,
                    help="processes the episodes are shared among (default 1; the figures "
                         "are the same whatever the number)")
    ap.add_argument("--drifting-quaternion", action="store_true",
                    help="the physics every policy shipped before the unit-quaternion mend was "
                         "trained in: Drake's unnormalized base quaternion "
                         "(PlantOptions(unit_quaternion=False))")
    args = ap.parse_args(argv)
    if args.seed + args.episodes > 2**32:
        ap.error(f"--seed + --episodes must stay below 2**32, got {args.seed + args.episodes}")
    if args.workers > 256:
        ap.error(f"--workers must be at most 256, got {args.workers}")
    if 0 <= args.seed < 16:
        print(f"note: seed {args.seed} is one of the training seeds (0–15)", file=sys.stderr)
    pf = PolicyFile.load(args.policy)
    if pf.robot:  # another robot's policy: its protocol (evaluation/robot.py)
        if args.variant or args.drifting_quaternion or args.workers > 1:
            ap.error("--variant, --drifting-quaternion and --workers are Ranger Max's; this "
                     f"policy is the robot {pf.robot.get('name')!r}'s")
        return _main_robot(pf, args)
    base = dataclasses.replace(pf.plant_options, unit_quaternion=False) \
        if args.drifting_quaternion else None
    bar = _progress(args)

    def on_episode(i, fell):
        if bar is not None:
            bar.update(1)

    try:
        ev = evaluate_variant(pf, args.variant, args.episodes, args.seed, base=base,
                              on_episode=on_episode, seconds=args.seconds,
                              workers=args.workers) if args.variant else \
            evaluate(pf, args.episodes, args.seed, plant_options=base, on_episode=on_episode,
                     seconds=args.seconds, workers=args.workers)
    finally:
        if bar is not None:
            bar.close()
    _report(ev.to_dict(), lambda: summary_table(ev, str(args.policy)),
            args)
    return ev
