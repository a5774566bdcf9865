"""The evaluation protocol for a policy of another robot (a spec robot, ferl_drake/Robot-v0).

The same protocol as Ranger Max's (ferl_drake.evaluation.evaluate): deterministic episodes of
10 s from rest on seeds from EVAL_SEED (disjoint from training's), falls with their Wilson 95 %
interval, each episode's gait after its first second: for two feet the biped classifier
(stand / hop / skip / walk / run), for four Hildebrand's pattern and ``quadruped_gait`` (walk /
trot / pace / bound / pronk / gallop / irregular), for other counts the pattern alone
("irregular"). The varied case's mean T_step and its correlation with the episode's speed
say whether the period shortens as the robot speeds up.
"""

from __future__ import annotations

import collections
import math

import numpy as np

from ferl_drake.control.policy import PolicyFile
from ferl_drake.evaluation.evaluate import EVAL_SEED, wilson

SKIP = 1.0  # s: the start from rest, left out of the gait


def episode_gait(contact: np.ndarray, vx: np.ndarray, fell: bool, dt: float = 0.01) -> str:
    """One episode's gait class from its (N, F) contact flags and forward speeds."""
    from ferl_drake.gait.footfalls import footfall_pattern, quadruped_gait
    from ferl_drake.gait.metrics import classify, gait_metrics

    if fell:
        return "fall"
    k = int(round(SKIP / dt))
    contact, vx = contact[k:], vx[k:]
    if len(contact) < 100:
        return "too short"
    if contact.shape[1] == 2:
        return classify(gait_metrics(contact, dt, vx))[0]
    try:
        pattern = footfall_pattern(contact, dt)
    except ValueError:  # a foot that never steps
        return "stand"
    return quadruped_gait(pattern) if contact.shape[1] == 4 else "irregular"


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
    episode's gait class, speeds, periods.

    :param env: a RobotEnv (or gymnasium.make's wrapper of one) whose time limit is at least
        `seconds`
    :param act: ``act(obs) -> action``
    """
    _check(episodes, seconds)
    feet = len(env.unwrapped.spec_.feet)
    steps = int(round(seconds / 0.01))
    gaits, speeds, periods, lengths = [], [], [], []
    falls = 0
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        contact, vx, t_step, fell = [], [], [], False
        for _ in range(steps):
            obs, _, terminated, truncated, info = env.step(act(obs))
            contact.append(info["contacts"])
            vx.append(info["vx"])
            t_step.append(info["t_step"])
            if terminated or truncated:
                fell = bool(terminated)
                break
        contact = np.array(contact, bool).reshape(-1, feet)
        falls += fell
        gaits.append(episode_gait(contact, np.array(vx), fell))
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
            "speed_period_correlation": corr, "mean_episode_s": float(np.mean(lengths))}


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
    return "\n".join(lines)
