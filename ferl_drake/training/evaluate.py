"""Deterministic evaluation of a policy file in the env: return, speed, falls, stepping."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import ferl_drake
from ferl_drake.control.policy import NeuralPolicy, PolicyFile
from ferl_drake.env import CONTROL_PERIOD
from ferl_drake.gait.metrics import debounce, touchdowns


@dataclasses.dataclass
class Evaluation:
    episodes: int
    mean_return: float
    std_return: float
    mean_length: float
    mean_vx: float  # m/s over all steps of all episodes
    fall_rate: float  # fraction of episodes that terminated (fell)
    touchdowns_per_s: tuple[float, float]  # left, right foot touchdowns per second
    alternation: float  # fraction of touchdowns whose previous touchdown was the other foot
    mean_t_step: float

    def to_dict(self):
        return dataclasses.asdict(self)


def evaluate(policy: str | Path | PolicyFile, episodes: int = 10, seed: int = 0,
             case: str | None = None) -> Evaluation:
    pf = policy if isinstance(policy, PolicyFile) else PolicyFile.load(policy)
    case = case or pf.default_case
    actor = NeuralPolicy(pf)
    env = gym.make(ferl_drake.ENV_ID, case=case, contact_info=True,
                   action_scale=pf.action_scale)
    returns, lengths, falls, vx, t_steps = [], [], 0, [], []
    touch, alternations, duration = np.zeros(2), [], 0.0
    for ep in range(episodes):
        obs, info = env.reset(seed=seed + ep)
        contact = [(info["left_contact"], info["right_contact"])]
        total, n = 0.0, 0
        while True:
            obs, r, term, trunc, info = env.step(actor.act(obs))
            total, n = total + r, n + 1
            vx.append(info["vx"])
            t_steps.append(info["t_step"])
            contact.append((info["left_contact"], info["right_contact"]))
            if term or trunc:
                falls += int(term)
                break
        # The gait analysis' touchdowns: contact chatter (≤ 20 ms) is not a step.
        td = touchdowns(debounce(np.array(contact, dtype=bool), CONTROL_PERIOD))
        touch += [len(x) for x in td]
        order = [f for _, f in sorted([(i, 0) for i in td[0]] + [(i, 1) for i in td[1]])]
        alternations += [a != b for a, b in zip(order, order[1:])]
        returns.append(total)
        lengths.append(n)
        duration += n * CONTROL_PERIOD
    return Evaluation(
        episodes=episodes, mean_return=float(np.mean(returns)),
        std_return=float(np.std(returns)), mean_length=float(np.mean(lengths)),
        mean_vx=float(np.mean(vx)), fall_rate=falls / episodes,
        touchdowns_per_s=tuple(float(x) for x in touch / duration),
        alternation=float(np.mean(alternations)) if alternations else float("nan"),
        mean_t_step=float(np.mean(t_steps)))


def main(argv=None):
    import argparse

    ap = argparse.ArgumentParser(prog="ferl evaluate", description=__doc__)
    ap.add_argument("policy")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args(argv)
    ev = evaluate(args.policy, args.episodes, args.seed)
    text = json.dumps(ev.to_dict(), indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return ev
