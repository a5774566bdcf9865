"""The evaluation protocol for a policy of another robot (a spec robot, ferl_drake/Robot-v0).

The same protocol as Ranger Max's (ferl_drake.evaluation.evaluate): deterministic episodes of
10 s from rest on seeds from EVAL_SEED (disjoint from training's), falls with their Wilson 95 %
interval, each episode's gait after its first second: for two feet the biped classifier
(stand / hop / skip / walk / run), for four Hildebrand's pattern and ``quadruped_gait`` (walk /
trot / pace / bound / pronk / gallop / irregular), for other counts the pattern alone
("irregular"). Before the feet are read, an episode whose robot rests a body other than its
feet on the ground (a torso or shank dragging) in at least DRAG_FRACTION of its ticks is a
"drag"; one where a foot never steps is "stand" below the biped's STAND_SPEED, else
"irregular". The varied case's mean T_step and its correlation with the episode's speed
say whether the period shortens as the robot speeds up. The footfall pattern itself (stride,
duty factors, phases, and strides per feedforward cycle: 1 when the feet follow the state
machine, 2 when they land once per state) is averaged over the episodes without a fall.
"""

from __future__ import annotations

import collections
import math

import numpy as np

from ferl_drake.control.policy import PolicyFile
from ferl_drake.evaluation.evaluate import EVAL_SEED, wilson

SKIP = 1.0  # s: the start from rest, left out of the gait
DRAG_FRACTION = 0.2  # of the ticks after SKIP with a body other than the feet on the ground


def episode_gait(contact: np.ndarray, vx: np.ndarray, fell: bool, dt: float = 0.01,
                 body: np.ndarray | None = None) -> str:
    """One episode's gait class from its (N, F) contact flags and forward speeds, and, given
    `body` (N flags: a body other than the feet on the ground), whether it drags."""
    from ferl_drake.gait.footfalls import footfall_pattern, quadruped_gait
    from ferl_drake.gait.metrics import STAND_SPEED, classify, gait_metrics

    if fell:
        return "fall"
    k = int(round(SKIP / dt))
    contact, vx = contact[k:], vx[k:]
    if len(contact) < 100:
        return "too short"
    if body is not None and float(np.mean(body[k:])) >= DRAG_FRACTION:
        return "drag"
    if contact.shape[1] == 2:
        return classify(gait_metrics(contact, dt, vx))[0]
    try:
        pattern = footfall_pattern(contact, dt)
    except ValueError:  # a foot that never steps: standing, or moving on the others
        return "stand" if abs(float(np.mean(vx))) < STAND_SPEED else "irregular"
    return quadruped_gait(pattern) if contact.shape[1] == 4 else "irregular"


def episode_footfalls(contact: np.ndarray, k_p: np.ndarray | None, fell: bool,
                      dt: float = 0.01) -> dict | None:
    """One episode's footfall pattern after its first second (None for a fall, a record too
    short, or a foot that never steps): stride period, duty factors and phases per foot, and,
    given the feedforward's state index `k_p` per step, the strides each foot makes per
    feedforward cycle (the cycle timed by the state machine's returns to its first state)."""
    from ferl_drake.gait.footfalls import footfall_pattern
    from ferl_drake.gait.limit_cycle import section_indices

    k = int(round(SKIP / dt))
    if fell or len(contact) - k < 100:
        return None
    try:
        p = footfall_pattern(contact[k:], dt)
    except ValueError:
        return None
    out = {"period": p.period, "duty": p.duty.tolist(), "phase": p.phase.tolist(),
           "strides_per_cycle": None}
    if k_p is not None:
        starts = section_indices(np.asarray(k_p)[k:])
        if len(starts) >= 2:
            out["strides_per_cycle"] = float(np.mean(np.diff(starts))) * dt / p.period
    return out


def mean_footfalls(episodes: list) -> dict | None:
    """The patterns of `episodes` (episode_footfalls' dicts, None left out) averaged: arithmetic
    means of period, duty and strides per cycle, circular means of the phases."""
    from ferl_drake.gait.footfalls import circular_mean

    eps = [e for e in episodes if e is not None]
    if not eps:
        return None
    per_cycle = [e["strides_per_cycle"] for e in eps if e["strides_per_cycle"] is not None]
    phases = np.array([e["phase"] for e in eps])
    return {"episodes": len(eps), "period": float(np.mean([e["period"] for e in eps])),
            "duty": np.mean([e["duty"] for e in eps], axis=0).tolist(),
            "phase": [circular_mean(phases[:, f]) for f in range(phases.shape[1])],
            "strides_per_cycle": float(np.mean(per_cycle)) if per_cycle else None}


def evaluate_robot(policy, episodes: int = 50, seed: int = EVAL_SEED, seconds: float = 10.0,
                   on_episode=None) -> dict:
    """The protocol's figures for a spec robot's policy file (RobotEnv(policy=...)).

    :param policy: a policy file (path, manifest name or PolicyFile) trained on a spec robot
    :param episodes: deterministic episodes, on seeds seed, seed + 1, …
    :param seconds: each episode's length (a fall ends it early)
    :param on_episode: called with (index, fell) after each episode (progress)
    """
    from ferl_drake.robot_env import RobotEnv

    _check(episodes, seconds)
    pf = policy if isinstance(policy, PolicyFile) else PolicyFile.load(policy)
    env = RobotEnv(policy=pf, max_episode_steps=int(round(seconds / 0.01)))
    return {"robot": env.spec_.name, "case": pf.case,
            **robot_episodes(env, env.policy_action, episodes, seed, seconds, on_episode)}


def robot_episodes(env, act, episodes: int, seed: int = EVAL_SEED, seconds: float = 10.0,
                   on_episode=None) -> dict:
    """`episodes` episodes of a controller in a RobotEnv (one the user trained with any
    library, e.g. SB3's ``model.predict``): falls with their Wilson 95 % interval, each
    episode's gait class, speeds, periods, and the mean footfall pattern (``footfalls``,
    see `mean_footfalls`).

    :param env: a RobotEnv (or gymnasium.make's wrapper of one) whose time limit is at least
        `seconds`
    :param act: ``act(obs) -> action``
    """
    _check(episodes, seconds)
    feet = len(env.unwrapped.spec_.feet)
    steps, skip = int(round(seconds / 0.01)), int(round(SKIP / 0.01))
    feedforward = env.unwrapped.case.feedforward
    gaits, speeds, periods, lengths, patterns, on_ground = [], [], [], [], [], []
    falls = 0
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        contact, vx, t_step, k_p, body, fell = [], [], [], [], [], False
        for _ in range(steps):
            obs, _, terminated, truncated, info = env.step(act(obs))
            contact.append(info["contacts"])
            body.append(info["body_contact"])
            vx.append(info["vx"])
            t_step.append(info["t_step"])
            k_p.append(info["k_p"])
            if terminated or truncated:
                fell = bool(terminated)
                break
        contact = np.array(contact, bool).reshape(-1, feet)
        falls += fell
        body = np.array(body, bool)
        gaits.append(episode_gait(contact, np.array(vx), fell, body=body))
        if not fell and len(body) > skip:
            on_ground.append(float(np.mean(body[skip:])))
        patterns.append(episode_footfalls(contact, k_p if feedforward else None, fell))
        speeds.append(float(np.mean(vx)))
        periods.append(float(np.mean(t_step)))
        lengths.append(len(vx) * 0.01)
        if on_episode is not None:
            on_episode(i, fell)
    lo, hi = wilson(falls, episodes)
    corr = float(np.corrcoef(speeds, periods)[0, 1]) if np.std(periods) > 1e-12 and \
        np.std(speeds) > 1e-12 else None
    return {"episodes": episodes, "seed": seed, "seconds": seconds, "falls": falls,
            "falls_ci": [lo, hi], "gaits": dict(collections.Counter(gaits).most_common()),
            "mean_vx": float(np.mean(speeds)), "mean_t_step": float(np.mean(periods)),
            "speed_period_correlation": corr, "mean_episode_s": float(np.mean(lengths)),
            "footfalls": mean_footfalls(patterns),
            # mean fraction of the ticks after the first second with a body other than the
            # feet on the ground, over the episodes without a fall (None: every one fell)
            "body_on_ground": float(np.mean(on_ground)) if on_ground else None}


def footfall_text(f: dict) -> str:
    """A mean footfall pattern in one phrase: stride, strides per feedforward cycle, duty
    factors and phases after the first foot's, feet in the spec's order."""
    per = "" if f["strides_per_cycle"] is None else \
        f", {f['strides_per_cycle']:.2f} per feedforward cycle"
    duty = "/".join(f"{d:.2f}" for d in f["duty"])
    phase = "/".join(f"{p:.2f}" for p in f["phase"])
    return f"stride {f['period']:.2f} s{per}; duty {duty}; phase {phase}"


def _check(episodes, seconds) -> None:
    if not (isinstance(episodes, int) and episodes >= 1):
        raise ValueError(f"episodes must be a whole number >= 1, got {episodes!r}")
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds >= 0.01):
        raise ValueError(f"seconds must be >= 0.01, got {seconds!r}")


def summary(ev: dict, name: str) -> str:
    """The figures as a few readable lines."""
    lo, hi = ev["falls_ci"]
    n = ev["episodes"]
    gaits = ", ".join(f"{g} {100 * k / n:.0f} %" for g, k in ev["gaits"].items())
    lines = [f"{name} ({ev['robot']}, {ev['case']}): {n} episodes of {ev['seconds']:g} s "
             f"from seed {ev['seed']}",
             f"  falls      {ev['falls']}/{n} = {100 * ev['falls'] / n:.0f} % "
             f"(95 % CI {100 * lo:.0f}–{100 * hi:.0f} %)",
             f"  gaits      {gaits}",
             f"  speed      {ev['mean_vx']:.2f} m/s; T_step {ev['mean_t_step']:.3f} s"]
    if ev["speed_period_correlation"] is not None:
        lines.append(f"  speed–period correlation over episodes "
                     f"{ev['speed_period_correlation']:+.2f}")
    if ev.get("body_on_ground"):
        lines.append(f"  dragging   a body other than the feet on the ground "
                     f"{100 * ev['body_on_ground']:.0f} % of the time")
    if ev.get("footfalls"):
        lines.append(f"  footfalls  {footfall_text(ev['footfalls'])} (over "
                     f"{ev['footfalls']['episodes']} episodes without a fall)")
    return "\n".join(lines)
