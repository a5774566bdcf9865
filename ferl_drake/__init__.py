"""ferl_drake: feedforward-enhanced RL of the Ranger Max biped in Drake (Ye & Wang, ICIRA 2023)."""

__version__ = "0.1.0"

import gymnasium as _gym

ENV_ID = "ferl_drake/RangerMax-v0"
if ENV_ID not in _gym.registry:
    # The env itself truncates at max_episode_steps (paper: 1000), so no TimeLimit wrapper.
    _gym.register(id=ENV_ID, entry_point="ferl_drake.env:RangerMaxEnv", disable_env_checker=False)
