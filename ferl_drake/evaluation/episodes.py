"""The one episode loop: a policy's episodes in the env of its trained Setting (its
deterministic action unless told how to act)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Iterator

import gymnasium as gym

import ferl_drake
from ferl_drake.control.policy import PolicyFile


@dataclasses.dataclass
class Episode:
    seed: int
    steps: int
    terminated: bool  # fell
    truncated: bool  # time limit, or a simulation error (info["sim_error"])
    info: dict  # the last step's

    @property
    def sim_error(self) -> str | None:
        return self.info.get("sim_error")


def run_episodes(policy, seeds: Iterable[int], *, on_step: Callable | None = None,
                 on_reset: Callable | None = None, reset_options: dict | None = None,
                 act: Callable | None = None, env=None, **env_kwargs) -> Iterator[Episode]:
    """Yields one Episode per seed: the policy's deterministic action at every step, in the env
    it was trained in (its Setting; `env_kwargs` such as ``plant_options``, ``domain`` or
    ``max_episode_steps`` replace fields explicitly).

    :param policy: a policy file, its manifest name, or a PolicyFile
    :param seeds: the episodes' reset seeds
    :param on_step: ``on_step(env, obs, reward, info)`` after every step (``env`` the unwrapped
        RangerMaxEnv: its plant context is the state after the step)
    :param on_reset: ``on_reset(env, obs, info)`` after every reset
    :param reset_options: the env's reset options for every episode (e.g. ``first_lift``)
    :param act: ``act(env, obs) -> action`` in place of the deterministic action (a noisy or a
        recording actor); the diagram's Saturation clips it to the action bounds
    :param env: an unwrapped env made for this policy, reused and left open (a study that
        runs several ways on one policy builds its diagram once); no `env_kwargs` with it
    """
    pf = policy if isinstance(policy, PolicyFile) else PolicyFile.load(policy)
    steps = env_kwargs.pop("max_episode_steps", None)
    if steps is not None and not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"max_episode_steps must be a whole number >= 1, got {steps!r}")
    own = env is None
    if own:
        env_kwargs.setdefault("contact_info", True)
        # gym.make keeps max_episode_steps for its own TimeLimit wrapper: the env is told directly
        env = gym.make(ferl_drake.ENV_ID, policy=pf, disable_env_checker=True,
                       **env_kwargs).unwrapped
    elif env_kwargs:
        raise ValueError(f"run_episodes: env given, so no env options: {sorted(env_kwargs)}")
    length = env.max_episode_steps  # a lent env gets its own length back
    if steps is not None:
        env.max_episode_steps = steps
    act = act or (lambda e, o: e.policy_action(o))
    try:
        for seed in seeds:
            obs, info = env.reset(seed=int(seed), options=reset_options)
            if on_reset is not None:
                on_reset(env, obs, info)
            n = 0
            while True:
                obs, r, term, trunc, info = env.step(act(env, obs))
                n += 1
                if on_step is not None:
                    on_step(env, obs, r, info)
                if term or trunc:
                    break
            yield Episode(int(seed), n, bool(term), bool(trunc), info)
    finally:
        if own:
            env.close()
        else:
            env.max_episode_steps = length
