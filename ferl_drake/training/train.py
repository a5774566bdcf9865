"""One training run, top to bottom: config → envs → PPO → callbacks → checkpoints → policy.

    ferl train --case ferl_varied --steps 8e6 --seed 0 --out runs/ferl_varied_s0
    ferl train --resume runs/ferl_varied_s0
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from importlib.metadata import version
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # spinning OpenMP threads starve envs

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.logger import configure  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import VecNormalize  # noqa: E402

import ferl_drake  # noqa: E402,F401  (registers the env id)
from ferl_drake.diagram import ActionScale  # noqa: E402
from ferl_drake.training.config import TrainConfig, load_config, save_config  # noqa: E402
from ferl_drake.training.vec_env import SplitVecEnv  # noqa: E402

ACTIVATIONS = {"silu": torch.nn.SiLU, "tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}
CURVE_FIELDS = ["timesteps", "wall_time_s", "steps_per_s", "episodes", "ep_rew_mean",
                "ep_len_mean", "ep_vx_mean"]


class TrainError(RuntimeError):
    """A training run cannot start or resume (the message says why); nothing was written."""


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


def make_env(case: str, env_kwargs: dict):
    # The env validates its own inputs; gymnasium's passive checker would only add cost.
    env = gym.make(ferl_drake.ENV_ID, case=case, disable_env_checker=True, **env_kwargs)
    return Monitor(EpisodeVelocity(env), info_keywords=("episode_vx",))


def linear_schedule(initial: float):
    """SB3 schedule: progress_remaining goes 1 → 0 over the whole run (resumes included)."""
    return functools.partial(_linear, initial)


def _linear(initial: float, progress_remaining: float) -> float:
    return initial * progress_remaining


def build_venv(config: TrainConfig, seed: int) -> VecNormalize:
    env_kwargs = dataclasses.asdict(config.env)
    del env_kwargs["joint_scale"]
    env_kwargs["action_scale"] = ActionScale(joint=config.joint_scale)
    fns = [functools.partial(make_env, config.case, env_kwargs)
           for _ in range(config.runtime.n_envs)]
    venv = SplitVecEnv(fns, processes=config.runtime.env_processes)
    venv.seed(seed)
    n = config.network_settings
    return VecNormalize(venv, norm_obs=n.normalize, norm_reward=False, clip_obs=n.clip_obs,
                        gamma=config.hyperparameters.gamma)


def build_model(config: TrainConfig, venv) -> PPO:
    h, n = config.hyperparameters, config.network_settings
    lr = linear_schedule(h.learning_rate) if h.learning_rate_schedule == "linear" \
        else h.learning_rate
    layers = [n.hidden_units] * n.num_layers
    return PPO(
        "MlpPolicy", venv,
        n_steps=config.n_steps, batch_size=h.batch_size, n_epochs=h.num_epoch,
        learning_rate=lr, ent_coef=h.beta, clip_range=h.epsilon, gae_lambda=h.lambd,
        gamma=h.gamma,
        policy_kwargs=dict(net_arch=dict(pi=layers, vf=layers),
                           activation_fn=ACTIVATIONS[n.activation],
                           log_std_init=float(np.log(n.init_action_std))),
        seed=config.seed, device="cpu", verbose=0,
    )


# -- checkpoints ------------------------------------------------------------------------------
def _write_json(path: Path, data: dict) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=2)
        f.write("\n")
    os.replace(tmp, path)


def save_checkpoint(run: Path, model: PPO, venv: VecNormalize, keep: int,
                    keep_every: int = 0) -> Path:
    """checkpoints/step_N/{model.zip, vecnormalize.pkl, state.json}, then latest.json.

    The folder is filled under a temporary name and renamed whole, and latest.json is
    replaced atomically after it: a kill at any moment leaves the previous checkpoint intact.
    """
    ckpts = run / "checkpoints"
    ckpts.mkdir(parents=True, exist_ok=True)
    step = int(model.num_timesteps)
    final = ckpts / f"step_{step:09d}"
    if final.exists():
        return final
    tmp = Path(tempfile.mkdtemp(dir=ckpts, prefix=".tmp_"))
    model.save(tmp / "model.zip")
    venv.save(str(tmp / "vecnormalize.pkl"))
    _write_json(tmp / "state.json", {"timesteps": step, "time": time.time(),
                                     "obs_rms_count": float(venv.obs_rms.count)})
    os.replace(tmp, final)
    _write_json(ckpts / "latest.json", {"dir": final.name, "timesteps": step})
    for old in sorted(ckpts.glob("step_*"))[:-keep]:
        if keep_every and int(old.name.split("_")[1]) % keep_every == 0:
            continue  # a milestone (e.g. the paper's ~2.4 M policies)
        shutil.rmtree(old, ignore_errors=True)
    return final


def latest_checkpoint(run: Path) -> Path:
    pointer = run / "checkpoints" / "latest.json"
    if not pointer.is_file():
        raise TrainError(f"no checkpoint to resume from in {run} (missing {pointer})")
    try:
        ckpt = run / "checkpoints" / json.loads(pointer.read_text())["dir"]
    except (ValueError, KeyError) as e:
        raise TrainError(f"corrupt checkpoint pointer {pointer}: {e}") from None
    for name in ("model.zip", "vecnormalize.pkl", "state.json"):
        if not (ckpt / name).is_file():
            raise TrainError(f"checkpoint {ckpt} is incomplete: {name} is missing")
    return ckpt


# -- callbacks --------------------------------------------------------------------------------
class TrainingCallback(BaseCallback):
    """Progress bar, the reward-curve CSV (paper Fig. 4), TensorBoard scalars, checkpoints,
    and the torch thread switch (1 thread while envs step, more for the update)."""

    def __init__(self, run: Path, config: TrainConfig, progress: bool = True,
                 wall_offset: float = 0.0):
        super().__init__()
        self.run, self.config, self.show_progress = run, config, progress
        self.wall_offset = wall_offset  # wall time of the sessions before a resume
        self.next_checkpoint = None
        self.bar = None
        self.t_start = None
        self.steps_start = 0
        self.episodes = 0

    def _on_training_start(self):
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
        if self.num_timesteps >= self.next_checkpoint:
            save_checkpoint(self.run, self.model, self.model.get_env(),
                            self.config.runtime.keep_checkpoints, self.config.runtime.keep_every)
            interval = self.config.runtime.checkpoint_interval
            self.next_checkpoint = (self.num_timesteps // interval + 1) * interval

    def _on_step(self) -> bool:
        self.episodes += int(np.sum(self.locals["dones"]))
        if self.bar is not None:
            self.bar.update(self.training_env.num_envs)
        return True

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
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=CURVE_FIELDS)
            if new:
                w.writeheader()
            w.writerow(row)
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


def _run_info(config: TrainConfig) -> dict:
    return {
        "case": config.case, "seed": config.seed, "max_steps": config.max_steps,
        "git_commit": _git_commit(), "command": sys.argv, "python": platform.python_version(),
        "versions": {p: version(p) for p in ("drake", "torch", "stable_baselines3",
                                              "gymnasium", "numpy")},
        "started": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def train(config: TrainConfig, out: str | Path, progress: bool = True) -> Path:
    """Starts a new run in `out` (which must not exist); returns the run folder."""
    run = Path(out)
    if run.exists():
        raise TrainError(f"run folder {run} exists; resume it with `ferl train --resume {run}` "
                         "or choose another --out")
    run.mkdir(parents=True)
    save_config(config, run / "config.yaml")
    _write_json(run / "run.json", _run_info(config))
    print(yaml_dump(config), flush=True)
    venv = build_venv(config, config.seed)
    model = build_model(config, venv)
    return _learn(run, config, model, venv, progress)


def resume(run: str | Path, progress: bool = True) -> Path:
    run = Path(run)
    if not (run / "config.yaml").is_file():
        raise TrainError(f"{run} is not a run folder (no config.yaml)")
    config = load_config(run / "config.yaml")
    ckpt = latest_checkpoint(run)
    state = json.loads((ckpt / "state.json").read_text())
    venv = build_venv(config, config.seed + state["timesteps"])  # fresh episodes, new seeds
    try:
        venv = VecNormalize.load(str(ckpt / "vecnormalize.pkl"), venv.venv)
        model = PPO.load(ckpt / "model.zip", env=venv, device="cpu")
    except Exception as e:
        venv.close()
        raise TrainError(f"checkpoint {ckpt} does not load: {e}") from None
    print(f"resuming {run} from {ckpt.name} ({model.num_timesteps} steps)", flush=True)
    wall = trim_curves(run, model.num_timesteps)
    return _learn(run, config, model, venv, progress, wall)


def trim_curves(run: Path, timesteps: int) -> float:
    """Drops the curve rows a killed run wrote after the checkpoint a resume starts from (the
    resume repeats those steps) and returns the wall time of the last row kept."""
    path = run / "curves.csv"
    if not path.is_file():
        return 0.0
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["timesteps"]) <= timesteps]
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CURVE_FIELDS)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)
    return float(rows[-1]["wall_time_s"]) if rows else 0.0


def _learn(run, config, model, venv, progress, wall_offset=0.0):
    model.set_logger(configure(str(run / "tb"), ["tensorboard"]))
    torch.set_num_threads(config.runtime.torch_threads)
    remaining = config.max_steps - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, reset_num_timesteps=False,
                        callback=TrainingCallback(run, config, progress, wall_offset))
        save_checkpoint(run, model, venv, config.runtime.keep_checkpoints,
                        config.runtime.keep_every)
        from ferl_drake.training.export import export_checkpoint

        export_checkpoint(latest_checkpoint(run), run / "policy.pt")
    finally:
        venv.close()
    return run


def yaml_dump(config: TrainConfig) -> str:
    import yaml

    return yaml.safe_dump(config.to_dict(), sort_keys=False)
