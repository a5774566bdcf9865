"""One training run, top to bottom: config → envs → PPO → callbacks → checkpoints → policy.

    ferl train --case ferl_varied --steps 8e6 --seed 0 --out runs/ferl_varied_s0
    ferl train --resume runs/ferl_varied_s0
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import fcntl
import functools
import io
import json
import math
import os
import platform
import signal
import subprocess
import sys
import time
from importlib.metadata import version
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecNormalize

import ferl_drake
from ferl_drake import atomic
from ferl_drake.control.actor import ACTIVATIONS
from ferl_drake.resources import model_file
from ferl_drake.training.checkpoint import (
    CheckpointError,
    find_checkpoint,
    load_into,
    milestone_steps,
    save_checkpoint,
)
from ferl_drake.training.config import ML_AGENTS_FLOORS, TrainConfig, load_config, save_config
from ferl_drake.training.errors import Interrupted, TrainError  # noqa: F401 (re-exported)

# Imported with the trainer, not at the run's end: a run that outlives a code change exports
# with the code it trained with.
from ferl_drake.training.export import export_checkpoint
from ferl_drake.training.fast import (
    FastPPO,
    FerlPolicy,
    native_bf16,
    resolve_precision,
)
from ferl_drake.training.vec_env import SplitVecEnv

CURVE_FIELDS = ["timesteps", "wall_time_s", "steps_per_s", "episodes", "ep_rew_mean",
                "ep_len_mean", "ep_vx_mean"]


class EpisodeVelocity(gym.Wrapper):
    """Adds the episode's mean forward velocity as info['episode_vx'] at its last step."""

    def reset(self, **kwargs):
        self._vx_sum, self._n = 0.0, 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        self._vx_sum += info["vx"]
        self._n += 1
        if term or trunc:
            info["episode_vx"] = self._vx_sum / self._n
        return obs, r, term, trunc, info


def make_env(case: str, env_kwargs: dict, randomization=None, starts=None):
    # The env validates its own inputs; gymnasium's passive checker would only add cost.
    env = gym.make(ferl_drake.ENV_ID, case=case, disable_env_checker=True, **env_kwargs)
    if starts is not None and starts.active:
        from ferl_drake.domain import started_from_records

        env = started_from_records(env, starts)
    if randomization is not None and randomization.active:
        from ferl_drake.domain import randomized

        env = randomized(env, randomization)
    return Monitor(EpisodeVelocity(env), info_keywords=("episode_vx",))


def linear_schedule(initial: float):
    """SB3 schedule: progress_remaining goes 1 → 0 over the whole run (resumes included)."""
    return functools.partial(_linear, initial)


def _linear(initial: float, progress_remaining: float) -> float:
    return initial * progress_remaining


def decayed_schedule(initial: float, floor: float):
    """ML-Agents' linear DecayedValue as an SB3 schedule: ``initial`` at the run's start,
    ``floor`` at max_steps (progress_remaining 1 → 0), resumes included."""
    return functools.partial(_decayed, initial, floor)


def _decayed(initial: float, floor: float, progress_remaining: float) -> float:
    return floor + (initial - floor) * max(progress_remaining, 0.0)


def make_robot_env(case: str, spec, env_kwargs: dict, randomization=None):
    """A spec robot's env (ferl_drake/Robot-v0) with the training wrappers of make_env."""
    env = gym.make(ferl_drake.ROBOT_ENV_ID, spec=spec, case=case, disable_env_checker=True,
                   **env_kwargs)
    if randomization is not None and randomization.active:
        from ferl_drake.domain import randomized

        env = randomized(env, randomization)
    return Monitor(EpisodeVelocity(env), info_keywords=("episode_vx",))


def build_venv(config: TrainConfig, seed: int) -> VecNormalize:
    env_kwargs = dataclasses.asdict(config.env)
    del env_kwargs["joint_scale"], env_kwargs["robot"], env_kwargs["t_step_ramp"]  # in the scale
    del env_kwargs["plant_step"], env_kwargs["plant_steps"], env_kwargs["frictions"]  # plants
    del env_kwargs["unit_quaternion"]  # in the plants too
    plants = config.env_plant_options()
    spec = config.robot_spec()
    if spec is not None:  # another robot: its spec carries model, feedforward and scales
        del env_kwargs["model"], env_kwargs["first_lift"]  # first_lift: left (checked)
        fns = [functools.partial(make_robot_env, config.case, spec,
                                 {**env_kwargs, "plant_options": p}, config.randomization)
               for p in plants]
    else:
        env_kwargs["model_path"] = model_file(env_kwargs.pop("model"))
        env_kwargs["feedforward"] = config.feedforward.params()
        env_kwargs["action_scale"] = config.action_scale()
        fns = [functools.partial(make_env, config.case, {**env_kwargs, "plant_options": p},
                                 config.randomization, config.starts) for p in plants]
    venv = SplitVecEnv(fns, processes=config.runtime.env_processes,
                       local=not config.runtime.fast_path)
    venv.seed(seed)
    n = config.network_settings
    return VecNormalize(venv, norm_obs=n.normalize, norm_reward=False, clip_obs=n.clip_obs,
                        gamma=config.hyperparameters.gamma)


def build_model(config: TrainConfig, venv) -> PPO:
    """SB3's PPO (runtime.fast_path false) or FastPPO (training/fast.py), same Table 1."""
    h, n, r = config.hyperparameters, config.network_settings, config.runtime
    lr = linear_schedule(h.learning_rate) if h.learning_rate_schedule == "linear" \
        else h.learning_rate
    layers = [n.hidden_units] * n.num_layers
    cls, policy = (FastPPO, FerlPolicy) if r.fast_path else (PPO, "MlpPolicy")
    # ML-Agents' linear schedules decay β and ε to its floors (hyperparameters.*_schedule)
    clip = decayed_schedule(h.epsilon, ML_AGENTS_FLOORS["epsilon"]) \
        if h.epsilon_schedule == "linear" else h.epsilon
    ent_schedule = decayed_schedule(h.beta, ML_AGENTS_FLOORS["beta"]) \
        if h.beta_schedule == "linear" else None
    fast = dict(sync_steps=r.sync_steps, batch_threads=r.torch_threads,
                mirror_loss=h.mirror_loss, ppo_loss=h.ppo_loss,
                ent_coef_schedule=ent_schedule) if r.fast_path else {}
    model = cls(
        policy, venv,
        n_steps=config.n_steps, batch_size=h.batch_size, n_epochs=h.num_epoch,
        learning_rate=lr, ent_coef=h.beta, clip_range=clip, gae_lambda=h.lambd,
        gamma=h.gamma, max_grad_norm=h.max_grad_norm or float("inf"),  # 0: no clip
        policy_kwargs=dict(net_arch=dict(pi=layers, vf=layers),
                           activation_fn=ACTIVATIONS[n.activation],
                           log_std_init=float(np.log(n.init_action_std)),
                           optimizer_kwargs=dict(eps=h.adam_eps)),
        seed=config.seed, device="cpu", verbose=0, **fast,
    )
    configure_model(model, config)
    return model


def configure_model(model: PPO, config: TrainConfig) -> None:
    """The run-time setting that a checkpoint does not carry: the precision."""
    if isinstance(model, FastPPO) and isinstance(model.policy, FerlPolicy):
        model.policy.set_precision(config.runtime.precision)


# -- checkpoints and the run lock -------------------------------------------------------------
def _keeping(config: TrainConfig) -> dict:
    """save_checkpoint's pruning arguments from the config: its milestones are never pruned."""
    r = config.runtime
    steps = milestone_steps(config.case, r.checkpoint_interval)
    return dict(keep=r.keep_checkpoints, keep_every=r.keep_every, config=config.to_dict(),
                interval=r.checkpoint_interval, milestones=tuple(steps.values()))


def latest_checkpoint(run: Path) -> Path:
    """The newest intact checkpoint folder of a run (training/checkpoint.py)."""
    try:
        return find_checkpoint(Path(run))[0]
    except CheckpointError as e:
        raise TrainError(str(e)) from None


@contextlib.contextmanager
def run_lock(run: Path):
    """One writer per run: an exclusive fcntl lock on RUN/.lock for the whole training.

    The OS drops the lock when its holder dies, so a lock left by a killed run is simply taken.
    """
    path = Path(run) / ".lock"
    try:  # O_NOFOLLOW: a .lock that is a symlink is refused, its target never written
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    except OSError as e:
        if path.is_symlink():
            raise TrainError(f"run {run}: {path.name} is a symbolic link; refusing to follow "
                             f"it (remove it)") from None
        raise TrainError(f"run {run}: cannot open {path.name}: {e.strerror}") from None
    f = os.fdopen(fd, "r+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.seek(0)
        holder = f.read().strip() or "another process"
        f.close()
        raise TrainError(f"run {run} is being trained by pid {holder}; wait for it or stop "
                         f"it first") from None
    try:
        f.seek(0)
        f.truncate()
        f.write(str(os.getpid()))
        f.flush()
        from ferl_drake.atomic import clean_temporaries

        clean_temporaries(run)  # a killed export's .policy.pt.*.tmp; the lock is ours now
        yield
    finally:
        f.close()  # releases the lock


# -- callbacks --------------------------------------------------------------------------------
class TrainingCallback(BaseCallback):
    """Progress bar, the reward-curve CSV (paper Fig. 4), TensorBoard scalars, checkpoints,
    the torch thread switch (1 thread while envs step, more for the update), and the
    annealed action noise's std before each rollout (TrainConfig.action_std, when set)."""

    def __init__(self, run: Path, config: TrainConfig, progress: bool = True,
                 wall_offset: float = 0.0, on_update=None):
        super().__init__()
        self.on_update = on_update  # called with each update's curve row (a sweep's report)
        self.run, self.config, self.show_progress = run, config, progress
        self.wall_offset = wall_offset  # wall time of the sessions before a resume
        self.next_checkpoint = None
        self.bar = None
        self.t_start = None
        self.steps_start = 0
        self.episodes = 0
        self.update_steps = 0  # steps of the last update: what the weights have learned from
        self.stop_requested = False  # set by Ctrl-C (SIGINT); the run stops at the next step

    def _on_training_start(self):
        if self.config.action_std(0) is not None:  # the annealed noise: a schedule, not learned
            self.model.policy.log_std.requires_grad_(False)
        interval = self.config.runtime.checkpoint_interval
        self.next_checkpoint = (self.num_timesteps // interval + 1) * interval
        self.t_start, self.steps_start = time.perf_counter(), self.num_timesteps
        if self.show_progress:
            from tqdm import tqdm

            self.bar = tqdm(total=self.config.max_steps, initial=self.num_timesteps,
                            unit="step", unit_scale=True, dynamic_ncols=True,
                            desc=f"{self.config.case} s{self.config.seed}")

    def _on_rollout_start(self):
        torch.set_num_threads(1)
        self.update_steps = self.num_timesteps
        std = self.config.action_std(self.num_timesteps)
        if std is not None:  # before the rollout's actor is sent to the workers
            with torch.no_grad():
                self.model.policy.log_std.fill_(math.log(std))
        if self.num_timesteps >= self.next_checkpoint:
            save_checkpoint(self.run, self.model, self.model.get_env(),
                            **_keeping(self.config))
            interval = self.config.runtime.checkpoint_interval
            self.next_checkpoint = (self.num_timesteps // interval + 1) * interval

    def _on_step(self) -> bool:
        self.episodes += int(np.sum(self.locals["dones"]))
        if self.bar is not None:
            self.bar.update(self.training_env.num_envs)
        return not self.stop_requested

    def _on_rollout_end(self):
        torch.set_num_threads(self.config.runtime.torch_threads)
        eps = list(self.model.ep_info_buffer)
        elapsed = time.perf_counter() - self.t_start
        row = {
            "timesteps": self.num_timesteps,
            "wall_time_s": round(self.wall_offset + elapsed, 2),
            "steps_per_s": round((self.num_timesteps - self.steps_start) / max(elapsed, 1e-9), 1),
            "episodes": self.episodes,  # in this session of the run
            "ep_rew_mean": np.mean([e["r"] for e in eps]) if eps else float("nan"),
            "ep_len_mean": np.mean([e["l"] for e in eps]) if eps else float("nan"),
            "ep_vx_mean": np.mean([e["episode_vx"] for e in eps]) if eps else float("nan"),
        }
        self.logger.record("rollout/ep_vx_mean", row["ep_vx_mean"])
        self.logger.record("time/steps_per_s", row["steps_per_s"])
        path = self.run / "curves.csv"
        new = not path.exists()
        with open(path, "a", newline="") as f:  # one appended row; trim_curves mends a torn one
            w = csv.DictWriter(f, fieldnames=CURVE_FIELDS)
            if new:
                w.writeheader()
            w.writerow(row)
            f.flush()
            os.fsync(f.fileno())
        if self.on_update is not None:
            self.on_update(dict(row))
        if self.bar is not None:
            self.bar.set_postfix(rew=f"{row['ep_rew_mean']:.0f}", len=f"{row['ep_len_mean']:.0f}",
                                 vx=f"{row['ep_vx_mean']:.2f}", sps=f"{row['steps_per_s']:.0f}")

    def _on_training_end(self):
        if self.bar is not None:
            self.bar.close()


# -- the run ----------------------------------------------------------------------------------
def _git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _run_info(config: TrainConfig, command: list[str] | None = None) -> dict:
    return {
        "case": config.case, "seed": config.seed, "max_steps": config.max_steps,
        "git_commit": _git_commit(), "command": command or sys.argv,
        "python": platform.python_version(),
        "versions": {p: version(p) for p in ("drake", "torch", "stable_baselines3",
                                              "gymnasium", "numpy")},
        "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        "fast_path": config.runtime.fast_path,
        "precision": resolve_precision(config.runtime.precision)
        if config.runtime.fast_path else "fp32",
        "cpu_native_bf16": native_bf16(),
    }


def _check_writable(folder: Path) -> None:
    parent = folder
    while not parent.exists():
        parent = parent.parent
    if not (parent.is_dir() and os.access(parent, os.W_OK | os.X_OK)):
        raise TrainError(f"cannot create {folder}: {parent} is not a writable folder")


def train(config: TrainConfig, out: str | Path, progress: bool = True,
          command: list[str] | None = None, on_update=None, quiet: bool = False) -> Path:
    """Starts a new run in `out` (which must not exist); returns the run folder.

    `command`: what the run record names as its command (default: this process's argv; a
    sweep passes its own, since a Ray worker's argv says nothing about the run).
    `on_update(row)`: called after each PPO update with its curves.csv row (a sweep reports it
    to Tune); `quiet`: print nothing (the config is in RUN/config.yaml).

    Everything is checked before the folder is made: the config (typed and range-checked when
    it was built), the output path, and the envs and model themselves (built first).
    """
    run = Path(out)
    if run.exists():
        raise TrainError(f"run folder {run} exists; resume it with `ferl train --resume {run}` "
                         "or choose another --out")
    _check_writable(run)
    venv = _build_checked(lambda: build_venv(config, config.seed))
    try:
        model = build_model(config, venv)
        try:
            run.mkdir(parents=True)
        except FileExistsError:
            raise TrainError(f"run folder {run} was created by someone else meanwhile") from None
    except BaseException:
        venv.close()
        raise
    with run_lock(run):
        save_config(config, run / "config.yaml")
        atomic.write_json(run / "run.json", _run_info(config, command))
        if not quiet:
            print(yaml_dump(config), flush=True)
        if config.max_steps < config.hyperparameters.buffer_size:
            print(f"note: max_steps {config.max_steps:,} is less than one PPO rollout: it "
                  f"trains {config.hyperparameters.buffer_size:,} steps", flush=True)
        return _learn(run, config, model, venv, progress, on_update=on_update, quiet=quiet)


def _build_checked(build):
    """Builds the envs; a model or env setting that does not work is a TrainError."""
    try:
        return build()
    except (ValueError, OSError, RuntimeError) as e:
        raise TrainError(f"the envs do not build: {e}") from None


def resume(run: str | Path, progress: bool = True, command: list[str] | None = None,
           on_update=None, quiet: bool = False) -> Path:
    """Continues a run from its newest intact checkpoint (the pointer is repaired if stale).

    Each resume is appended to the run record's ``resumes`` (step, time, git commit, command):
    a run that outlives a session may finish on other code or another machine."""
    run = Path(run)
    if not (run / "config.yaml").is_file():
        raise TrainError(f"{run} is not a run folder (no config.yaml)")
    config = load_config(run / "config.yaml")
    with run_lock(run):
        try:
            ckpt, state, skipped = find_checkpoint(run)
        except CheckpointError as e:
            raise TrainError(str(e)) from None
        for why in skipped:
            print(f"skipping a damaged checkpoint: {why}", file=sys.stderr, flush=True)
        steps = int(state["timesteps"])
        venv = _build_checked(lambda: build_venv(config, config.seed + steps))  # new episodes
        try:
            model = build_model(config, venv)
            load_into(ckpt, model, venv)
            model.set_random_seed(config.seed + steps)
        except CheckpointError as e:
            venv.close()
            raise TrainError(f"checkpoint {ckpt} does not load: {e}") from None
        except BaseException:
            venv.close()
            raise
        if not quiet:
            print(f"resuming {run} from {ckpt.name} ({model.num_timesteps} steps)", flush=True)
        _record_resume(run, model.num_timesteps, command)
        wall = trim_curves(run, model.num_timesteps)
        return _learn(run, config, model, venv, progress, wall, on_update, quiet)


def _record_resume(run: Path, timesteps: int, command: list[str] | None) -> None:
    path = run / "run.json"
    try:
        info = json.loads(path.read_text())
    except (OSError, ValueError):
        info = None
    if not isinstance(info, dict):  # no record to extend: say so, the resume still goes on
        print(f"{path} is missing or unreadable: this resume is not recorded", file=sys.stderr,
              flush=True)
        return
    info.setdefault("resumes", []).append({
        "timesteps": int(timesteps), "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        "git_commit": _git_commit(), "command": command or sys.argv})
    atomic.write_json(path, info)


def trim_curves(run: Path, timesteps: int) -> float:
    """Drops the curve rows a killed run wrote after the checkpoint a resume starts from (the
    resume repeats those steps), and a row torn by a kill; returns the last kept wall time."""
    path = run / "curves.csv"
    if not path.is_file():
        return 0.0

    def whole(r):
        try:
            return all(r.get(k) not in (None, "") for k in CURVE_FIELDS) and \
                int(r["timesteps"]) <= timesteps and float(r["wall_time_s"]) >= 0
        except ValueError:
            return False

    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if whole(r)]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CURVE_FIELDS, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    atomic.write_text(path, buf.getvalue())
    return float(rows[-1]["wall_time_s"]) if rows else 0.0


def _learn(run, config, model, venv, progress, wall_offset=0.0, on_update=None, quiet=False):
    """model.learn to max_steps, then the final checkpoint and policy.pt. Ctrl-C stops it at
    the next step with a checkpoint of the last update (exit status 130 from the CLI)."""
    model.set_logger(configure(str(run / "tb"), ["tensorboard"]))
    torch.set_num_threads(config.runtime.torch_threads)
    remaining = config.max_steps - model.num_timesteps
    callback = TrainingCallback(run, config, progress, wall_offset, on_update)

    def on_sigint(signum, frame):
        if callback.stop_requested:  # a second Ctrl-C: stop now, the last checkpoint stands
            raise KeyboardInterrupt
        callback.stop_requested = True

    previous = signal.signal(signal.SIGINT, on_sigint) \
        if threading_is_main() else None
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, reset_num_timesteps=False, callback=callback)
        if callback.stop_requested:
            model.num_timesteps = callback.update_steps  # the partial rollout is not learned
        save_checkpoint(run, model, venv, **_keeping(config))
        if callback.stop_requested:
            raise Interrupted(f"stopped at {model.num_timesteps} steps with a checkpoint; "
                              f"continue with `ferl train --resume {run}`")
        export_checkpoint(latest_checkpoint(run), run / "policy.pt")
        if not quiet:
            print(f"wrote {run / 'policy.pt'} ({model.num_timesteps:,} steps); curves: "
                  f"{run / 'curves.csv'}, TensorBoard: tensorboard --logdir {run / 'tb'}",
                  flush=True)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
        venv.close()
    return run


def threading_is_main() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def yaml_dump(config: TrainConfig) -> str:
    import yaml

    return yaml.safe_dump(config.to_dict(), sort_keys=False)
