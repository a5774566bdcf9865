"""A vector env that splits its envs over a few processes, this one optionally included.

SB3's SubprocVecEnv puts one env per process: 16 processes on 2 cores spend their time in
pipes and context switches (a probe here saw it slower than one process). Here each process
steps a group of envs, one message per group per step, and the main process steps its group
while the others step theirs. A group follows SB3's DummyVecEnv semantics (auto-reset,
``terminal_observation``, ``TimeLimit.truncated``, ``reset_infos``) without its per-step
``deepcopy`` of the infos, which cost ~60 µs per env step here.

For the fast PPO path (training/fast.py) a worker can also hold a copy of the actor and run
``k`` steps of its envs on its own (``run_chunk``): it normalizes with the statistics it is
given, samples with the noise it is given, and returns what the rollout buffer needs.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from typing import Any, NamedTuple

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper

from ferl_drake.control.actor import normalize


class EnvGroup(DummyVecEnv):
    """DummyVecEnv whose step returns fresh arrays and the envs' own info dicts."""

    def step_wait(self):
        obs_list, rews, dones, infos = [], np.empty(self.num_envs, np.float32), \
            np.empty(self.num_envs, bool), []
        for i, (env, action) in enumerate(zip(self.envs, self.actions)):
            obs, rew, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if done:
                info["terminal_observation"] = obs
                obs, self.reset_infos[i] = env.reset()
            obs_list.append(obs)
            rews[i], dones[i] = rew, done
            infos.append(info)
        return np.stack(obs_list), rews, dones, infos


class ChunkRunner:
    """A worker's actor copy and the loop that runs ``k`` steps of its envs with it.

    Computes what SB3's PPO computes per step (VecNormalize's normalization, the actor's
    mean, mean + noise · std, the clip to the action bounds) with the statistics and noise
    the trainer sends, so the trainer's RNG stream and statistics stay the only ones.
    """

    def __init__(self, venv: EnvGroup):
        self.venv, self.hidden, self.head, self.last_obs = venv, None, None, None
        self.env_time = 0.0  # seconds inside the envs' steps, for the profile
        self.low, self.high = venv.action_space.low, venv.action_space.high

    def load(self, spec) -> None:
        """Takes the trainer's actor (control/actor.py's ActorSpec)."""
        import torch

        net = spec.build()
        # bf16: the hidden layers in bf16 (half the weights to stream through the caches the
        # envs use), the head in fp32, as the trainer's autocast computes it.
        self.bf16 = spec.bf16
        self.hidden = net[:-1].to(torch.bfloat16) if self.bf16 else net[:-1]
        self.head = net[-1]
        self.std = torch.from_numpy(spec.log_std).exp()
        self.norm, self.clip_obs, self.eps = spec.norm_obs, spec.clip_obs, spec.epsilon

    def normalize(self, obs, mean, var):
        if not self.norm:
            return obs.astype(np.float32)
        return normalize(obs, mean, var, self.eps, self.clip_obs).astype(np.float32)

    def run(self, mean, var, noise):
        import torch

        k, n = noise.shape[0], self.venv.num_envs
        obs_n = np.empty((k, n, self.last_obs.shape[1]), np.float32)
        raw = np.empty((k,) + self.last_obs.shape)
        actions = np.empty(noise.shape, np.float32)
        rewards, dones = np.empty((k, n), np.float32), np.empty((k, n), bool)
        infos = []
        for j in range(k):
            obs_n[j] = self.normalize(self.last_obs, mean, var)
            with torch.no_grad():
                x = torch.from_numpy(obs_n[j])
                mu = self.head(self.hidden(x.bfloat16()).float() if self.bf16 else
                               self.hidden(x))
                a = mu + torch.from_numpy(noise[j]) * (torch.ones_like(mu) * self.std)
            actions[j] = a.numpy()
            t0 = time.perf_counter()
            self.venv.step_async(np.clip(actions[j], self.low, self.high))
            raw[j], rewards[j], dones[j], step_infos = self.venv.step_wait()
            self.env_time += time.perf_counter() - t0
            self.last_obs = raw[j]
            # Only what the trainer reads: episode statistics and time-limit bootstrapping.
            infos.append({i: {key: info[key] for key in ("episode", "terminal_observation",
                                                         "TimeLimit.truncated") if key in info}
                          for i, info in enumerate(step_infos) if dones[j, i]})
        return obs_n, actions, raw, rewards, dones, infos


def _die_with_parent() -> None:
    """Linux: the kernel sends this worker SIGTERM when the trainer dies, even by SIGKILL."""
    import ctypes
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the trainer's to handle
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass  # elsewhere the closed pipe ends the worker at its next message


# -- the messages a worker takes (one NamedTuple each: typed, and pickled as cheaply as a
# tuple; the reply is the handler's value) -------------------------------------------------
class Step(NamedTuple):
    actions: np.ndarray  # one row per env of the group


class Reset(NamedTuple):
    seeds: list
    options: list


class LoadActor(NamedTuple):
    spec: Any  # control/actor.py's ActorSpec


class RunChunk(NamedTuple):  # k steps of the group's envs by the worker's actor (ChunkRunner.run)
    mean: np.ndarray
    var: np.ndarray
    noise: np.ndarray  # (k, envs, actions)


class Busy(NamedTuple):  # seconds busy and inside the envs since the last Busy
    pass


class GetAttr(NamedTuple):
    name: str
    indices: list


class SetAttr(NamedTuple):
    name: str
    value: Any
    indices: list


class EnvMethod(NamedTuple):
    name: str
    args: tuple
    kwargs: dict
    indices: list


class IsWrapped(NamedTuple):
    wrapper: type
    indices: list


class Spaces(NamedTuple):
    pass


class Close(NamedTuple):
    pass


class _Group:
    """A group of envs and what one message does to it (a worker's, or the local group's)."""

    def __init__(self, venv: EnvGroup):
        self.venv, self.runner, self.busy = venv, ChunkRunner(venv), 0.0

    def handle(self, msg):
        venv = self.venv
        match msg:
            case RunChunk(mean, var, noise):
                t0 = time.perf_counter()
                out = self.runner.run(mean, var, noise)
                self.busy += time.perf_counter() - t0
                return out
            case Step(actions):
                t0 = time.perf_counter()
                venv.step_async(actions)
                out = venv.step_wait()
                self.busy += time.perf_counter() - t0
                return out
            case LoadActor(spec):
                return self.runner.load(spec)
            case Busy():
                out = (self.busy, self.runner.env_time)
                self.busy = self.runner.env_time = 0.0
                return out
            case Reset(seeds, options):
                venv._seeds, venv._options = seeds, options
                obs = self.runner.last_obs = venv.reset()
                return obs, venv.reset_infos
            case GetAttr(name, indices):
                return venv.get_attr(name, indices)
            case SetAttr(name, value, indices):
                return venv.set_attr(name, value, indices)
            case EnvMethod(name, args, kwargs, indices):
                return venv.env_method(name, *args, indices=indices, **kwargs)
            case IsWrapped(wrapper, indices):
                return venv.env_is_wrapped(wrapper, indices)
            case Spaces():
                return venv.observation_space, venv.action_space
        raise TypeError(f"a worker takes the messages of training/vec_env.py, got {msg!r}")


def _worker(remote, parent_remote, env_fns_wrapper, parent_pid):
    parent_remote.close()
    _die_with_parent()
    if os.getppid() != parent_pid:  # the trainer died before the death signal was armed
        return
    import torch

    torch.set_num_threads(1)
    group = _Group(EnvGroup(env_fns_wrapper.var))
    try:
        while True:
            msg = remote.recv()
            if isinstance(msg, Close):
                group.venv.close()
                remote.close()
                return
            remote.send(group.handle(msg))
    except (EOFError, KeyboardInterrupt, BrokenPipeError, ConnectionResetError):
        pass  # the trainer is gone


class SplitVecEnv(VecEnv):
    """`len(env_fns)` envs in `processes` groups.

    ``local=True``: group 0 runs in this process, which steps it while the workers step theirs
    (the plain SB3 path). ``local=False``: every group has a worker and this process only
    infers (the fast path: the workers never wait for the trainer's own envs).
    """

    def __init__(self, env_fns, processes: int = 2, start_method: str = "spawn",
                 local: bool = True):
        n = len(env_fns)
        if not 1 <= processes <= n:
            raise ValueError(f"processes must be in 1..{n}, got {processes}")
        self.groups = [g for g in np.array_split(np.arange(n), processes)]
        if not local:  # an empty local group; the workers take all the envs
            self.groups.insert(0, np.arange(0))
        self.local = EnvGroup([env_fns[i] for i in self.groups[0]]) if local else None
        ctx = mp.get_context(start_method)
        self.remotes, self.processes = [], []
        for group in self.groups[1:]:
            remote, work_remote = ctx.Pipe()
            proc = ctx.Process(
                target=_worker,
                args=(work_remote, remote, CloudpickleWrapper([env_fns[i] for i in group]),
                      os.getpid()),
                daemon=True)
            proc.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(proc)
        self.closed = False
        self._local_actions = None
        if self.local is not None:
            spaces = self.local.observation_space, self.local.action_space
        else:
            self.remotes[0].send(Spaces())
            spaces = self.remotes[0].recv()
        super().__init__(n, *spaces)

    # -- stepping ---------------------------------------------------------------------------
    def step_async(self, actions):
        for remote, group in zip(self.remotes, self.groups[1:]):
            remote.send(Step(actions[group]))
        self._local_actions = actions[self.groups[0]]

    def step_wait(self):
        parts = []
        if self.local is not None:
            self.local.step_async(self._local_actions)
            parts.append(self.local.step_wait())
        parts += [r.recv() for r in self.remotes]
        obs = np.concatenate([p[0] for p in parts])
        rewards = np.concatenate([p[1] for p in parts])
        dones = np.concatenate([p[2] for p in parts])
        infos = [info for p in parts for info in p[3]]
        return obs, rewards, dones, infos

    def reset(self):
        seeds, options = list(self._seeds), list(self._options)
        for remote, group in zip(self.remotes, self.groups[1:]):
            remote.send(Reset([seeds[i] for i in group], [options[i] for i in group]))
        parts = []
        if self.local is not None:
            self.local._seeds = [seeds[i] for i in self.groups[0]]
            self.local._options = [options[i] for i in self.groups[0]]
            parts.append((self.local.reset(), self.local.reset_infos))
        parts += [r.recv() for r in self.remotes]
        self.reset_infos = [info for p in parts for info in p[1]]
        self._reset_seeds()
        self._reset_options()
        return np.concatenate([p[0] for p in parts])

    # -- the fast path: workers that infer ---------------------------------------------------
    def load_actor(self, spec) -> None:
        """Gives every worker the actor (an ActorSpec, control/actor.py); needs
        ``local=False``."""
        if self.local is not None:
            raise RuntimeError("load_actor needs SplitVecEnv(local=False)")
        for remote in self.remotes:
            remote.send(LoadActor(spec))
        for remote in self.remotes:
            remote.recv()

    def send_chunk(self, mean, var, noise) -> None:
        """Starts ``noise.shape[0]`` steps of every env by the workers' actors, in parallel;
        ``recv_chunk`` collects them (the trainer may work in between)."""
        for remote, group in zip(self.remotes, self.groups[1:]):
            remote.send(RunChunk(mean, var, noise[:, group]))
        self._chunk_len = noise.shape[0]

    def recv_chunk(self):
        """The chunk ``send_chunk`` started. Returns, each with a leading (step, env) shape:
        normalized observations acted on, unclipped actions, raw next observations, rewards,
        dones; and per step a dict {env index: info} of the envs that finished then."""
        parts = [remote.recv() for remote in self.remotes]
        out = [np.concatenate([p[i] for p in parts], axis=1) for i in range(5)]
        infos = [{} for _ in range(self._chunk_len)]
        for part, group in zip(parts, self.groups[1:]):
            for j, step_infos in enumerate(part[5]):
                for i, info in step_infos.items():
                    infos[j][int(group[i])] = info
        return (*out, infos)

    def worker_busy(self) -> list[tuple[float, float]]:
        """Per worker since the last call (then reset): seconds busy (stepping, or running
        chunks), and of those the seconds inside the envs' own steps (run_chunk only)."""
        for remote in self.remotes:
            remote.send(Busy())
        return [remote.recv() for remote in self.remotes]

    def close(self):
        if self.closed:
            return
        for remote in self.remotes:
            remote.send(Close())
        for proc in self.processes:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
        if self.local is not None:
            self.local.close()
        self.closed = True

    # -- attribute access, per env index -----------------------------------------------------
    def _route(self, indices):
        """Yields (group number, local indices, global positions) for the requested envs."""
        indices = list(self._get_indices(indices))
        for g, group in enumerate(self.groups):
            local = [int(np.flatnonzero(group == i)[0]) for i in indices if i in group]
            if local:
                yield g, local

    def _call(self, g, msg):
        if g == 0:
            return _Group(self.local).handle(msg)
        self.remotes[g - 1].send(msg)
        return self.remotes[g - 1].recv()

    def get_attr(self, attr_name, indices=None):
        out = []
        for g, local in self._route(indices):
            out += self._call(g, GetAttr(attr_name, local))
        return out

    def set_attr(self, attr_name, value, indices=None):
        for g, local in self._route(indices):
            self._call(g, SetAttr(attr_name, value, local))

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        out = []
        for g, local in self._route(indices):
            out += self._call(g, EnvMethod(method_name, method_args, method_kwargs, local))
        return out

    def env_is_wrapped(self, wrapper_class, indices=None):
        out = []
        for g, local in self._route(indices):
            out += self._call(g, IsWrapped(wrapper_class, local))
        return out
