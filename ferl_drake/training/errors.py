"""The errors a training run stops with: light to import, so the CLI catches them before torch
and stable-baselines3 load."""


class TrainError(RuntimeError):
    """A training run cannot start or resume (the message says why); nothing was written."""


class Interrupted(TrainError):
    """Training was stopped by Ctrl-C; a checkpoint was written."""
