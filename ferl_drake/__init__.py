"""ferl_drake: feedforward-enhanced RL of the Ranger Max biped in Drake (Ye & Wang, ICIRA 2023)."""

__version__ = "0.1.0"

import logging as _logging
import os as _os

# Before torch loads (the package is imported first): spinning OpenMP threads starve the env
# workers on 2 cores (docs/PERFORMANCE.md). The one place this is set.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import gymnasium as _gym


class _HarmlessDrakeWarnings(_logging.Filter):
    """Drops the Drake warnings every plant here triggers and that do not apply: the ground is
    a rigid half space (nothing here is deformable), and Meshcat's collision layer cannot draw
    it (a thin box is registered as its visual instead, ferl_drake/model.py). Others pass."""

    MESSAGES = ("half spaces are not currently supported for deformable contact",
                "Meshcat does not display HalfSpace geometry")

    def filter(self, record: _logging.LogRecord) -> bool:
        message = record.getMessage()
        return not any(m in message for m in self.MESSAGES)


_logging.getLogger("drake").addFilter(_HarmlessDrakeWarnings())

ENV_ID = "ferl_drake/RangerMax-v0"
if ENV_ID not in _gym.registry:
    # The env itself truncates at max_episode_steps (paper: 1000), so no TimeLimit wrapper.
    _gym.register(id=ENV_ID, entry_point="ferl_drake.env:RangerMaxEnv", disable_env_checker=False)
ROBOT_ENV_ID = "ferl_drake/Robot-v0"  # any spec robot (ferl_drake.robot_env)
if ROBOT_ENV_ID not in _gym.registry:
    _gym.register(id=ROBOT_ENV_ID, entry_point="ferl_drake.robot_env:RobotEnv",
                  disable_env_checker=False)
