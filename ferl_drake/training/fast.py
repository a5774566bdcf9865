"""The fast PPO path: SB3's PPO with a cheaper rollout loop (and an opt-in bf16 update).

Same algorithm, same semantics as stable-baselines3's PPO (docs/PERFORMANCE.md#training):

- **The workers infer.** Each env worker holds a copy of the actor (sent once per rollout) and
  runs its envs for ``sync_steps`` steps on its own; the trainer process only draws the noise
  from torch's RNG (the draws SB3 makes), keeps the normalization statistics and fills the
  buffer. With ``sync_steps = 1`` that is SB3's PPO step for step (tested: the same first
  update); larger chunks remove the per-step wait of one core for the other.
- **Collection infers the actor only.** SB3 runs actor and critic for every step; the critic's
  values (and the log-probabilities) are needed only for GAE, so they are computed here in one
  batched pass over the whole rollout after it, with both cores, while the envs wait anyway.
- **bf16, opt-in** (``precision: bf16``, ``bf16-actor``; ``auto`` only where the CPU has it
  natively, AVX512-BF16 or AMX): the hidden layers run under ``torch.autocast`` in the update
  and in inference; the heads (action mean, value), log-std, losses and the optimizer stay
  fp32. A 2.4× faster update (AMX), but less learning: 20–33 % lower returns by 2.46 M steps
  in three model-v1 runs, and on model v2 (three seeds, with 32 envs) returns 11 % under the
  fp32 seeds' and deterministic 2.46 M policies that fall in 94–100 % of episodes against
  20–74 % (docs/PERFORMANCE.md#learning-with-the-fast-path), so fp32 is the default.
- **Mirror loss, opt-in** (``mirror_loss=w > 0``; Ranger Max only, whose closed loop is its
  own mirror image: tests/test_symmetry.py): each minibatch's PPO loss gets Yu, Turk & Liu's
  (2018) symmetry term w · mean ‖μ(s) − M_a μ(M_o s)‖², μ the action mean, M_o the mirror of
  an observation (legs swapped, roll and yaw negated, the feedforward half a cycle on) and
  M_a that of an action (legs swapped), so the policy is pulled towards acting as its own
  mirror image. The normalization statistics also see every observation's mirror image, so
  they stay mirror-symmetric and the mirror of a normalized observation is exact. Beyond the
  paper (the robust setting's candidate F, docs/evaluation.md). It replaced augmenting the
  rollout with its mirror image, which diverged: from an asymmetric policy some mirrored
  actions had log-probabilities of −1,000 nats and worse, and their importance ratios
  overflowed (its first run, 1.37 M steps; docs/results.md#status). The loss has no ratio.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import MlpExtractor
from stable_baselines3.common.utils import explained_variance, obs_as_tensor

from ferl_drake.control.actor import ActorSpec, activation_name
from ferl_drake.control.observation import (
    FEEDFORWARD_STATES,
    MIRROR_OBS_INDEX,
    MIRROR_OBS_SIGN,
    OBS,
    mirror_action_index,
    mirror_observation,
)
from ferl_drake.training.config import PPO_LOSSES

# bf16: the hidden layers of both nets; bf16-actor: the actor's only (the critic's value
# regression keeps fp32); auto: bf16-actor where the CPU has native bf16, else fp32.
PRECISIONS = ("auto", "fp32", "bf16", "bf16-actor")


def native_bf16() -> bool:
    """True where the CPU computes bf16 natively (AVX512-BF16 or AMX); autocast is slower
    than fp32 elsewhere (torch's docs)."""
    try:
        return bool(torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported())
    except AttributeError:  # an older torch: read the flags
        try:
            flags = Path("/proc/cpuinfo").read_text()
        except OSError:
            return False
        return "avx512_bf16" in flags or "amx_bf16" in flags


def resolve_precision(precision: str) -> str:
    """'auto' → 'bf16-actor' on a CPU with native bf16, else 'fp32'."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if precision == "auto":
        return "bf16-actor" if native_bf16() else "fp32"
    return precision


class AutocastMlpExtractor(MlpExtractor):
    """SB3's MlpExtractor whose hidden layers may run in bf16; outputs are always fp32.

    The same modules and state-dict keys as MlpExtractor: checkpoints and policy export do
    not see the difference. With both flags off it computes exactly what MlpExtractor does.
    """

    bf16_actor: bool = False
    bf16_critic: bool = False

    def _run(self, net, features, bf16: bool):
        if not bf16:
            return net(features)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            out = net(features)
        return out.float()

    def forward_actor(self, features):
        return self._run(self.policy_net, features, self.bf16_actor)

    def forward_critic(self, features):
        return self._run(self.value_net, features, self.bf16_critic)


class FerlPolicy(ActorCriticPolicy):
    """SB3's MlpPolicy with the autocast-capable extractor."""

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = AutocastMlpExtractor(
            self.features_dim, net_arch=self.net_arch, activation_fn=self.activation_fn,
            device=self.device)

    def set_precision(self, precision: str) -> None:
        p = resolve_precision(precision)
        self.mlp_extractor.bf16_actor = p in ("bf16", "bf16-actor")
        self.mlp_extractor.bf16_critic = p == "bf16"


@contextlib.contextmanager
def torch_threads(n: int):
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def ml_agents_policy_loss(advantages: torch.Tensor, log_prob: torch.Tensor,
                          old_log_prob: torch.Tensor, clip: float) -> torch.Tensor:
    """ML-Agents' clipped surrogate (its ``trust_region_policy_loss``): the importance ratio
    of each action dimension, r_d = exp(log π_d − log π_old,d), clipped on its own to
    [1 − ε, 1 + ε], and −min(r_d A, clip(r_d) A) averaged over the minibatch and the
    dimensions. SB3 (and Schulman et al.) clip one ratio, the product of the r_d; with one
    dimension the two are the same.

    :param advantages: (batch,) advantages (normalized or not, as the caller chose)
    :param log_prob: (batch, dims) log-probabilities of the actions under the policy now
    :param old_log_prob: (batch, dims) the same under the rollout's policy
    :param clip: ε
    """
    return _per_dim_surrogate(advantages, torch.exp(log_prob - old_log_prob), clip)


def _per_dim_surrogate(advantages: torch.Tensor, ratio: torch.Tensor,
                       clip: float) -> torch.Tensor:
    """``ml_agents_policy_loss`` given the (batch, dims) ratios, which the trainer also
    needs for its clip fraction."""
    a = advantages[:, None]
    return -torch.min(a * ratio, a * torch.clamp(ratio, 1 - clip, 1 + clip)).mean()


class FastPathError(ValueError):
    """FastPPO was given a model or env the fast path cannot run."""


class FastPPO(PPO):
    """PPO whose envs step in workers that infer the actor themselves; see the module doc.

    Needs a ``VecNormalize`` over a ``SplitVecEnv(local=False)`` (else a FastPathError names
    what is missing).
    ``sync_steps``: steps the workers run between two synchronizations with the trainer. 1 is
    SB3's PPO exactly (statistics updated and noise drawn at every step); k > 1 normalizes
    k steps with the statistics of the chunk's start, as ML-Agents does within a trajectory
    chunk, and updates them with all k steps after it (a run's first chunks are shorter, so the
    statistics have always seen at least as many observations as a chunk holds).
    ``batch_threads``: torch threads of the batched pass after a rollout (the envs idle then).
    """

    eval_chunk: int = 4096  # rows per batched forward pass (bounds its memory)

    def __init__(self, *args, sync_steps: int = 1, batch_threads: int = 1,
                 mirror_loss: float = 0.0, ppo_loss: str = "sb3", ent_coef_schedule=None,
                 **kwargs):
        """:param sync_steps: steps the workers run between two syncs (1: SB3's PPO exactly)
        :param batch_threads: torch threads of the batched pass after a rollout
        :param mirror_loss: the weight of the symmetry term (0: none; Ranger Max's 28
            observations; see the module doc and ``train``)
        :param ppo_loss: "sb3" (SB3's loss) or "ml-agents" (ML-Agents' PPO loss, the
            paper's trainer: the ratio clipped per action dimension, the entropy bonus on the
            entropy averaged over the dimensions; ``ml_agents_policy_loss``)
        :param ent_coef_schedule: None (``ent_coef`` constant, SB3's) or a function of SB3's
            progress_remaining (1 → 0) that sets ``ent_coef`` before each update
        The other arguments are SB3's PPO's."""
        if not (isinstance(sync_steps, int) and sync_steps >= 1
                and isinstance(batch_threads, int) and batch_threads >= 1):
            raise ValueError(f"sync_steps and batch_threads must be whole numbers >= 1, got "
                             f"{sync_steps!r} and {batch_threads!r}")
        if not (isinstance(mirror_loss, (int, float)) and 0 <= mirror_loss < float("inf")):
            raise ValueError(f"mirror_loss must be a finite number >= 0, got {mirror_loss!r}")
        if ppo_loss not in PPO_LOSSES:
            raise ValueError(f"ppo_loss must be one of {PPO_LOSSES}, got {ppo_loss!r}")
        if ent_coef_schedule is not None and not callable(ent_coef_schedule):
            raise ValueError("ent_coef_schedule must be None or a function of the progress")
        super().__init__(*args, **kwargs)
        self.sync_steps, self.batch_threads = sync_steps, batch_threads
        self.mirror_loss = float(mirror_loss)
        self.ppo_loss, self.ent_coef_schedule = ppo_loss, ent_coef_schedule
        if self.mirror and self.observation_space.shape != (len(MIRROR_OBS_INDEX),):
            raise FastPathError(f"the mirror loss knows Ranger Max's "
                                f"{len(MIRROR_OBS_INDEX)} observations, not "
                                f"{self.observation_space.shape}")
        self._kp_stats = None  # mirror: per rollout step, the k_p (mean, var) it was normalized by

    @property
    def mirror(self) -> bool:
        """Whether the mirror loss is on (its statistics and update)."""
        return self.mirror_loss > 0

    def _workers(self, env):
        """The SplitVecEnv whose workers run the rollout; FastPathError names the first of the
        fast path's requirements this model or env does not meet (never a silent SB3 loop)."""
        from stable_baselines3.common.vec_env import VecNormalize

        from ferl_drake.training.vec_env import SplitVecEnv

        inner = getattr(env, "venv", None)
        for ok, need in (
                (isinstance(env, VecNormalize), "a VecNormalize env"),
                (isinstance(inner, SplitVecEnv), "a SplitVecEnv inside the VecNormalize"),
                (isinstance(inner, SplitVecEnv) and inner.local is None,
                 "every env in a worker (SplitVecEnv(local=False))"),
                (isinstance(self.action_space, spaces.Box), "a Box action space"),
                (not self.use_sde, "no gSDE (use_sde=False)"),
                (isinstance(self.policy, FerlPolicy), "the FerlPolicy")):
            if not ok:
                raise FastPathError(f"the fast PPO path needs {need}; build SB3's PPO instead "
                                    f"(runtime.fast_path: false)")
        return inner

    def actor_spec(self, env) -> ActorSpec:
        """What a worker needs to act as this policy does (ChunkRunner.load)."""
        p = self.policy
        layers = list(p.mlp_extractor.policy_net) + [p.action_net]
        net = torch.nn.Sequential(*layers)
        linear = [m for m in layers if isinstance(m, torch.nn.Linear)]
        return ActorSpec(
            state={k: v.detach().numpy().copy() for k, v in net.state_dict().items()},
            hidden=[m.out_features for m in linear[:-1]], activation=activation_name(layers[1]),
            obs_dim=linear[0].in_features, act_dim=linear[-1].out_features,
            log_std=p.log_std.detach().numpy().copy(), norm_obs=env.norm_obs,
            clip_obs=env.clip_obs, epsilon=env.epsilon,
            bf16=bool(getattr(p.mlp_extractor, "bf16_actor", False)))

    def collect_rollouts(self, env, callback, rollout_buffer, n_rollout_steps) -> bool:
        """SB3's rollout, with the envs' steps and the actor's inference in the workers.

        Per chunk of at most ``sync_steps`` steps: the trainer draws the noise and sends the
        normalization statistics; every worker runs its envs through the chunk on its own copy
        of the actor and returns observations, actions, rewards, dones and infos; the trainer
        stores them in the rollout buffer and updates the statistics. After the rollout one
        batched pass computes values and log-probabilities (``_batched_pass``), bootstraps the
        truncated episodes and the GAE returns — what SB3's loop computes step by step.
        """
        assert self._last_obs is not None, "No previous observation was provided"
        workers = self._workers(env)
        self.policy.set_training_mode(False)
        rollout_buffer.reset()
        callback.on_rollout_start()
        workers.load_actor(self.actor_spec(env))
        rb, rms, n_envs = rollout_buffer, env.obs_rms, env.num_envs
        act_dim = self.action_space.shape[0]
        update_rms = env.training and env.norm_obs
        truncated = []  # (step, env, normalized terminal observation): bootstrapped after
        n_steps = 0

        def send(start):
            # A chunk never holds more observations than the statistics it is normalized with
            # have seen (1, 2, 4, … steps at a run's start, then sync_steps): early statistics
            # of a few reset states would otherwise clip a whole chunk to ±clip_obs.
            seen = max(1, int(rms.count // n_envs)) if update_rms else self.sync_steps
            k = min(self.sync_steps, seen, n_rollout_steps - start)
            # SB3 draws one (n_envs, act_dim) standard normal per step from torch's RNG.
            noise = np.stack([torch.empty(n_envs, act_dim).normal_().numpy() for _ in range(k)])
            workers.send_chunk(rms.mean.copy(), rms.var.copy(), noise)
            # k_p's statistics where the mirror reads k_p back (other robots lay out their
            # observations otherwise)
            sent_stats.append((k, rms.mean[OBS["k_p"]], rms.var[OBS["k_p"]]) if self.mirror
                              else (k, 0.0, 1.0))
            return start + k

        sent_stats = []  # (steps, k_p mean, k_p var) of each chunk sent, oldest first
        kp_stats = np.zeros((n_rollout_steps, 2))

        sent = send(0)
        while n_steps < n_rollout_steps:
            obs_n, actions, raw, rewards, dones_k, infos_k = workers.recv_chunk()
            k, kp_mean, kp_var = sent_stats.pop(0)
            kp_stats[n_steps:n_steps + k] = kp_mean, kp_var
            if update_rms:  # k = 1: SB3's update exactly; else one update with the chunk
                batch = raw[0] if len(raw) == 1 else raw.reshape(-1, raw.shape[-1])
                rms.update(np.concatenate([batch, mirror_observation(batch)]) if self.mirror
                           else batch)
            if sent < n_rollout_steps:  # the workers run the next chunk while this one is filed
                sent = send(sent)
            for j in range(len(raw)):
                dones = dones_k[j]
                infos = [infos_k[j].get(i, {}) for i in range(n_envs)]
                for idx in np.flatnonzero(dones):
                    info = infos[idx]
                    if "terminal_observation" in info:
                        info["terminal_observation"] = env.normalize_obs(
                            info["terminal_observation"])
                        if info.get("TimeLimit.truncated", False):
                            truncated.append((n_steps, idx, info["terminal_observation"]))
                rb.observations[n_steps] = obs_n[j]
                rb.actions[n_steps] = actions[j]
                rb.rewards[n_steps] = rewards[j]
                rb.episode_starts[n_steps] = self._last_episode_starts
                self.num_timesteps += n_envs
                callback.update_locals(locals())
                if not callback.on_step():
                    if sent > n_steps + len(raw) - j:  # a chunk is still running: drain it
                        workers.recv_chunk()
                    return False
                self._update_info_buffer(infos, dones)
                self._last_episode_starts = dones
                n_steps += 1
        new_obs = self._last_obs = env.normalize_obs(raw[-1])
        with torch_threads(self.batch_threads):
            values, log_probs, last_values, terminal_values = self._batched_pass(
                rb, new_obs, [t[2] for t in truncated])
        for (step, idx, _), v in zip(truncated, terminal_values):
            rb.rewards[step, idx] += self.gamma * v
        rb.values[:] = values
        rb.log_probs[:] = log_probs
        rb.pos, rb.full = rb.buffer_size, True
        rb.compute_returns_and_advantage(last_values=last_values, dones=dones)
        self._kp_stats = kp_stats
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    def _setup_learn(self, total_timesteps, callback=None, reset_num_timesteps=True,
                     tb_log_name="run", progress_bar=False):
        """SB3's; with ``mirror``, the statistics also see the first reset's mirror image
        (VecNormalize.reset updated them with the reset observations)."""
        resets = reset_num_timesteps or self._last_obs is None
        out = super()._setup_learn(total_timesteps, callback, reset_num_timesteps,
                                   tb_log_name, progress_bar)
        env = self._vec_normalize_env
        if self.mirror and resets and env is not None and env.training and env.norm_obs:
            env.obs_rms.update(mirror_observation(env.get_original_obs()))
        return out

    def train(self) -> None:
        """SB3's PPO update; with ``mirror_loss`` w, each minibatch's loss also has the
        symmetry term w · mean over the minibatch of ‖μ(s) − M_a μ(M_o s)‖² (Yu et al. 2018);
        with ``ppo_loss`` "ml-agents", ML-Agents' surrogate (``ml_agents_policy_loss``) and
        entropy (the mean over the action's dimensions) replace SB3's; with an
        ``ent_coef_schedule``, ``ent_coef`` is set from it first.

        Otherwise as SB3's ``PPO.train``: per epoch, minibatches of a random permutation of the
        rollout; normalized advantages, the clipped surrogate, the (optionally clipped) value
        loss, the entropy bonus, the KL early stop, gradient clipping and the same logs, plus
        ``train/symmetry_loss``; the same minibatches too (the rollout flattened env-major and
        permuted by the same draw), so with a vanishing weight it is SB3's update (tested)."""
        if self.ent_coef_schedule is not None:
            self.ent_coef = float(self.ent_coef_schedule(self._current_progress_remaining))
            self.logger.record("train/ent_coef", self.ent_coef)
        if not self.mirror and self.ppo_loss == "sb3":
            return super().train()
        p, rb = self.policy, self.rollout_buffer
        per_dim = self.ppo_loss == "ml-agents"
        p.set_training_mode(True)
        self._update_learning_rate(p.optimizer)
        clip = self.clip_range(self._current_progress_remaining)
        clip_vf = (None if self.clip_range_vf is None
                   else self.clip_range_vf(self._current_progress_remaining))
        n = rb.buffer_size * rb.n_envs

        def rows(a):  # RolloutBuffer.swap_and_flatten's order: env-major
            return torch.as_tensor(np.asarray(a, np.float32).swapaxes(0, 1).reshape(n, -1))

        obs, actions = rows(rb.observations), rows(rb.actions)
        mirrored = rows(self.mirror_normalized(rb.observations)) if self.mirror else None
        old_values, old_log_probs, advantages, returns = (
            rows(a).flatten() for a in (rb.values, rb.log_probs, rb.advantages, rb.returns))
        if per_dim:  # the policy has not moved since its rollout: the old per-dimension ones
            old_log_probs = self.log_probs_per_dimension(obs, actions)
        swap = torch.as_tensor(mirror_action_index(actions.shape[1]))
        logs = {k: [] for k in ("entropy_loss", "policy_gradient_loss", "value_loss",
                                "clip_fraction", "symmetry_loss")}
        for _ in range(self.n_epochs):
            kls, stop = [], False
            for idx in torch.as_tensor(np.random.permutation(n)).split(self.batch_size):
                dist = p.get_distribution(obs[idx])
                values = p.predict_values(obs[idx]).flatten()
                adv = advantages[idx]
                if self.normalize_advantage and len(adv) > 1:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                if per_dim:
                    log_prob = dist.distribution.log_prob(actions[idx])  # (batch, dims)
                    dim_log_ratio = log_prob - old_log_probs[idx]
                    clipped = torch.exp(dim_log_ratio)  # per dimension: the loss, the clip fraction
                    policy_loss = _per_dim_surrogate(adv, clipped, clip)
                    entropy = dist.distribution.entropy().mean(1)
                    log_ratio = dim_log_ratio.sum(1)  # joint: the KL estimate
                    ratio = torch.exp(log_ratio)
                else:
                    log_prob, entropy = dist.log_prob(actions[idx]), dist.entropy()
                    log_ratio = log_prob - old_log_probs[idx]
                    ratio = clipped = torch.exp(log_ratio)
                    policy_loss = -torch.min(
                        adv * ratio, adv * torch.clamp(ratio, 1 - clip, 1 + clip)).mean()
                if clip_vf is not None:
                    values = old_values[idx] + torch.clamp(values - old_values[idx],
                                                           -clip_vf, clip_vf)
                value_loss = torch.nn.functional.mse_loss(returns[idx], values)
                entropy_loss = -torch.mean(entropy)
                if self.mirror:
                    mirror_mean = p.get_distribution(mirrored[idx]).distribution.mean[:, swap]
                    symmetry_loss = (dist.distribution.mean - mirror_mean).square().sum(1).mean()
                else:
                    symmetry_loss = torch.zeros(())
                loss = (policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
                        + self.mirror_loss * symmetry_loss)
                with torch.no_grad():
                    kls.append(torch.mean((ratio - 1) - log_ratio).item())
                for k, v in (("entropy_loss", entropy_loss), ("policy_gradient_loss",
                             policy_loss), ("value_loss", value_loss),
                             ("symmetry_loss", symmetry_loss),
                             ("clip_fraction", (torch.abs(clipped - 1) > clip).float().mean())):
                    logs[k].append(v.item())
                if self.target_kl is not None and kls[-1] > 1.5 * self.target_kl:
                    stop = True
                    break
                p.optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(p.parameters(), self.max_grad_norm)
                p.optimizer.step()
            self._n_updates += 1
            if stop:
                break
        for k, v in logs.items():
            if k != "symmetry_loss" or self.mirror:
                self.logger.record(f"train/{k}", np.mean(v))
        self.logger.record("train/approx_kl", np.mean(kls))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained_variance(
            rb.values.flatten(), rb.returns.flatten()))
        self.logger.record("train/std", torch.exp(p.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip)
        if clip_vf is not None:
            self.logger.record("train/clip_range_vf", clip_vf)

    def log_probs_per_dimension(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """(rows, dims): each action dimension's log-probability under the policy now (before
        an update: the rollout's policy; their sums are the buffer's log_probs), in chunks of
        ``eval_chunk`` rows."""
        with torch.no_grad():
            return torch.cat([self.policy.get_distribution(o).distribution.log_prob(a)
                              for o, a in zip(obs.split(self.eval_chunk),
                                              actions.split(self.eval_chunk))])

    def mirror_normalized(self, obs: np.ndarray) -> np.ndarray:
        """The mirror images of a rollout's normalized observations (n_steps, n_envs, 28).
        The statistics are mirror-symmetric (they are updated with both), so normalizing
        commutes with the mirror's signs and swaps; the feedforward state k_p is read back,
        moved half a cycle on and normalized again with the statistics its step used."""
        env = self.get_env()
        if env is None or not env.norm_obs:
            return mirror_observation(obs).astype(obs.dtype)
        out = obs[..., MIRROR_OBS_INDEX] * MIRROR_OBS_SIGN.astype(obs.dtype)
        i = OBS["k_p"]
        mean, var = self._kp_stats[:, :1], self._kp_stats[:, 1:]
        scale = np.sqrt(var + env.epsilon)
        k = np.mod(np.rint(obs[..., i] * scale + mean) + FEEDFORWARD_STATES // 2,
                   FEEDFORWARD_STATES)
        out[..., i] = np.clip((k - mean) / scale, -env.clip_obs, env.clip_obs)
        return out

    @torch.no_grad()
    def _evaluate(self, obs: np.ndarray, acts: np.ndarray):
        """Values and log-probabilities of (n_steps, n_envs, ·) observations and actions, in
        chunks of eval_chunk rows; each (n_steps, n_envs)."""
        n, e = obs.shape[:2]
        obs, acts = obs.reshape(n * e, -1), acts.reshape(n * e, -1)
        values, log_probs = np.empty(n * e, np.float32), np.empty(n * e, np.float32)
        for lo in range(0, n * e, self.eval_chunk):
            hi = min(lo + self.eval_chunk, n * e)
            o = obs_as_tensor(obs[lo:hi], self.device)
            v, lp, _ = self.policy.evaluate_actions(o, torch.as_tensor(acts[lo:hi]))
            values[lo:hi] = v.flatten().numpy()
            log_probs[lo:hi] = lp.numpy()
        return values.reshape(n, e), log_probs.reshape(n, e)

    @torch.no_grad()
    def _batched_pass(self, rb, last_obs, terminal_obs):
        """Values and log-probabilities of the whole rollout, as SB3 computes them per step."""
        e = rb.n_envs
        values, log_probs = self._evaluate(rb.observations, rb.actions)
        extra = np.concatenate([last_obs] + [t[None] for t in terminal_obs]).astype(np.float32)
        tail = self.policy.predict_values(obs_as_tensor(extra, self.device)).flatten()
        return values, log_probs, tail[:e].reshape(e, 1), tail[e:].numpy()
