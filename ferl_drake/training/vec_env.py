"""A vector env that splits its envs over a few processes, this one included.

SB3's SubprocVecEnv puts one env per process: 16 processes on 2 cores spend their time in
pipes and context switches (a probe here saw it slower than one process). Here each process
steps a group of envs, one message per group per step, and the main process steps its group
while the others step theirs. A group follows SB3's DummyVecEnv semantics (auto-reset,
``terminal_observation``, ``TimeLimit.truncated``, ``reset_infos``) without its per-step
``deepcopy`` of the infos, which cost ~60 µs per env step here.
"""

from __future__ import annotations

import multiprocessing as mp
import os

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper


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


def _worker(remote, parent_remote, env_fns_wrapper):
    parent_remote.close()
    import torch

    torch.set_num_threads(1)
    venv = EnvGroup(env_fns_wrapper.var)
    try:
        while True:
            cmd, data = remote.recv()
            if cmd == "step":
                venv.step_async(data)
                remote.send(venv.step_wait())
            elif cmd == "reset":
                venv._seeds, venv._options = data
                obs = venv.reset()
                remote.send((obs, venv.reset_infos))
            elif cmd == "get_attr":
                remote.send(venv.get_attr(*data))
            elif cmd == "set_attr":
                remote.send(venv.set_attr(*data))
            elif cmd == "env_method":
                name, args, kwargs, indices = data
                remote.send(venv.env_method(name, *args, indices=indices, **kwargs))
            elif cmd == "is_wrapped":
                remote.send(venv.env_is_wrapped(*data))
            elif cmd == "spaces":
                remote.send((venv.observation_space, venv.action_space))
            elif cmd == "close":
                venv.close()
                remote.close()
                return
            else:
                raise NotImplementedError(cmd)
    except (EOFError, KeyboardInterrupt):
        pass


class SplitVecEnv(VecEnv):
    """`len(env_fns)` envs in `processes` groups; group 0 runs in this process."""

    def __init__(self, env_fns, processes: int = 2, start_method: str = "spawn"):
        n = len(env_fns)
        if not 1 <= processes <= n:
            raise ValueError(f"processes must be in 1..{n}, got {processes}")
        self.groups = [g for g in np.array_split(np.arange(n), processes)]
        self.local = EnvGroup([env_fns[i] for i in self.groups[0]])
        ctx = mp.get_context(start_method)
        self.remotes, self.processes = [], []
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # inherited by the workers
        for group in self.groups[1:]:
            remote, work_remote = ctx.Pipe()
            proc = ctx.Process(
                target=_worker,
                args=(work_remote, remote, CloudpickleWrapper([env_fns[i] for i in group])),
                daemon=True)
            proc.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(proc)
        self.closed = False
        self._local_actions = None
        super().__init__(n, self.local.observation_space, self.local.action_space)

    # -- stepping ---------------------------------------------------------------------------
    def step_async(self, actions):
        for remote, group in zip(self.remotes, self.groups[1:]):
            remote.send(("step", actions[group]))
        self._local_actions = actions[self.groups[0]]

    def step_wait(self):
        self.local.step_async(self._local_actions)
        parts = [self.local.step_wait()] + [r.recv() for r in self.remotes]
        obs = np.concatenate([p[0] for p in parts])
        rewards = np.concatenate([p[1] for p in parts])
        dones = np.concatenate([p[2] for p in parts])
        infos = [info for p in parts for info in p[3]]
        return obs, rewards, dones, infos

    def reset(self):
        seeds, options = list(self._seeds), list(self._options)
        for remote, group in zip(self.remotes, self.groups[1:]):
            remote.send(("reset", ([seeds[i] for i in group], [options[i] for i in group])))
        self.local._seeds = [seeds[i] for i in self.groups[0]]
        self.local._options = [options[i] for i in self.groups[0]]
        parts = [(self.local.reset(), self.local.reset_infos)]
        parts += [r.recv() for r in self.remotes]
        self.reset_infos = [info for p in parts for info in p[1]]
        self._reset_seeds()
        self._reset_options()
        return np.concatenate([p[0] for p in parts])

    def close(self):
        if self.closed:
            return
        for remote in self.remotes:
            remote.send(("close", None))
        for proc in self.processes:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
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

    def _call(self, g, cmd, data):
        if g == 0:
            return {
                "get_attr": lambda: self.local.get_attr(*data),
                "set_attr": lambda: self.local.set_attr(*data),
                "env_method": lambda: self.local.env_method(
                    data[0], *data[1], indices=data[3], **data[2]),
                "is_wrapped": lambda: self.local.env_is_wrapped(*data),
            }[cmd]()
        self.remotes[g - 1].send((cmd, data))
        return self.remotes[g - 1].recv()

    def get_attr(self, attr_name, indices=None):
        out = []
        for g, local in self._route(indices):
            out += self._call(g, "get_attr", (attr_name, local))
        return out

    def set_attr(self, attr_name, value, indices=None):
        for g, local in self._route(indices):
            self._call(g, "set_attr", (attr_name, value, local))

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        out = []
        for g, local in self._route(indices):
            out += self._call(g, "env_method", (method_name, method_args, method_kwargs, local))
        return out

    def env_is_wrapped(self, wrapper_class, indices=None):
        out = []
        for g, local in self._route(indices):
            out += self._call(g, "is_wrapped", (wrapper_class, local))
        return out
