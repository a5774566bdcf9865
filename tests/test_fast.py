"""The fast PPO path (training/fast.py) learns what SB3's PPO learns."""

import copy
import json

import numpy as np
import pytest
import torch
from test_training import tiny

from ferl_drake.training.config import ConfigError, TrainConfig
from ferl_drake.training.fast import FastPPO, native_bf16, resolve_precision
from ferl_drake.training.train import build_model, build_venv, train


def first_update(fast: bool, precision="fp32", sync=1, processes=2):
    """One rollout and one update of a tiny ferl_varied run whose episodes hit the time limit
    (so the time-limit bootstrap is in the comparison); constant LR (a linear schedule is 0 at
    the last update)."""
    c = tiny("ferl_varied", steps=256, **{
        "runtime.fast_path": fast, "runtime.precision": precision, "runtime.sync_steps": sync,
        "runtime.env_processes": processes, "env.max_episode_steps": 20,
        "hyperparameters.learning_rate_schedule": "constant"})
    venv = build_venv(c, c.seed)
    try:
        model = build_model(c, venv)
        before = {k: v.clone() for k, v in model.policy.state_dict().items()}
        model.learn(total_timesteps=256)
        rb = model.rollout_buffer
        return {"before": before, "after": dict(model.policy.state_dict()),
                "obs": rb.observations.copy(), "rewards": rb.rewards.copy(),
                "values": rb.values.copy(), "log_probs": rb.log_probs.copy(),
                "starts": rb.episode_starts.copy(),
                "rms": venv.obs_rms.mean.copy(), "model": type(model)}
    finally:
        venv.close()


def update_difference(a, b) -> float:
    """‖Δa − Δb‖ / ‖Δa‖ over all parameters, Δ the first update's change."""
    num = sum(float(((a["after"][k] - a["before"][k]) - (b["after"][k] - b["before"][k]))
                    .norm() ** 2) for k in a["before"])
    den = sum(float((a["after"][k] - a["before"][k]).norm() ** 2) for k in a["before"])
    return (num / den) ** 0.5


@pytest.fixture(scope="module")
def sb3_fp32():
    return first_update(False)


def test_fast_path_fp32_is_sb3s_ppo(sb3_fp32):
    fast = first_update(True, sync=1)
    assert sb3_fp32["model"].__name__ == "PPO" and fast["model"] is FastPPO
    # The same transitions (the noise is SB3's RNG stream, the statistics its per-step ones),
    # to float32 roundoff: bitwise on the Intel machines, a few ulps on an AMD EPYC one, where
    # the batched and the per-step forward passes round differently...
    np.testing.assert_allclose(fast["obs"], sb3_fp32["obs"], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(fast["rms"], sb3_fp32["rms"], rtol=1e-5, atol=1e-7)
    # ...including the time-limit bootstrap r + γ V(terminal) of the truncated episodes...
    assert sb3_fp32["starts"][1:].sum() >= 8  # 64 steps per env, truncated every 20
    np.testing.assert_array_equal(fast["starts"], sb3_fp32["starts"])
    np.testing.assert_allclose(fast["rewards"], sb3_fp32["rewards"], rtol=1e-6, atol=1e-6)
    # ...the batched values and log-probabilities equal SB3's per-step ones...
    np.testing.assert_allclose(fast["values"], sb3_fp32["values"], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(fast["log_probs"], sb3_fp32["log_probs"], rtol=1e-6, atol=1e-5)
    # ...and so the first update.
    assert update_difference(sb3_fp32, fast) < 1e-5
    assert sum(float((sb3_fp32["after"][k] - sb3_fp32["before"][k]).abs().max())
               for k in sb3_fp32["before"]) > 1e-3  # it did update


def test_fast_path_bf16_update_within_two_percent(sb3_fp32):
    """bf16 (autocast hidden layers, fp32 heads): the first update within 2 % of fp32's
    (measured here: 0.3–0.4 %)."""
    bf16 = first_update(True, precision="bf16", sync=1)
    assert update_difference(sb3_fp32, bf16) < 0.02


def test_fast_path_bf16_actor_update_within_one_percent(sb3_fp32):
    """bf16 in the actor only (the shipped configs' `auto` on a CPU with native bf16)."""
    actor = first_update(True, precision="bf16-actor", sync=1)
    assert update_difference(sb3_fp32, actor) < 0.01


def test_fast_path_chunks_fill_the_buffer_like_sb3(sb3_fp32):
    """sync_steps > 1 normalizes a chunk with the statistics of its start: the same number of
    transitions and statistics over the same observations, other normalized values."""
    chunked = first_update(True, sync=16)
    assert chunked["obs"].shape == sb3_fp32["obs"].shape
    assert np.all(np.isfinite(chunked["obs"])) and np.all(np.isfinite(chunked["values"]))
    assert not np.array_equal(chunked["obs"], sb3_fp32["obs"])
    assert update_difference(sb3_fp32, chunked) > 1e-3


def test_precision_is_resolved_and_recorded(tmp_path):
    assert resolve_precision("fp32") == "fp32"
    assert resolve_precision("auto") == ("bf16-actor" if native_bf16() else "fp32")
    with pytest.raises(ValueError, match="precision must be one of"):
        resolve_precision("fp16")
    with pytest.raises(ConfigError, match="runtime.precision must be auto, fp32, bf16"):
        TrainConfig().replace(**{"runtime.precision": "fp8"})
    with pytest.raises(ConfigError, match="runtime.sync_steps must be >= 1"):
        TrainConfig().replace(**{"runtime.sync_steps": 0})
    run = train(tiny("ferl_fixed", steps=256, **{"runtime.precision": "auto"}), tmp_path / "r",
                progress=False)
    info = json.loads((run / "run.json").read_text())
    assert info["fast_path"] is True and info["cpu_native_bf16"] == native_bf16()
    assert info["precision"] == resolve_precision("auto")


def test_autocast_extractor_matches_mlp_extractor_in_fp32():
    from stable_baselines3.common.torch_layers import MlpExtractor

    from ferl_drake.training.fast import AutocastMlpExtractor

    torch.manual_seed(0)
    plain = MlpExtractor(28, dict(pi=[32, 32], vf=[32, 32]), torch.nn.SiLU)
    fast = AutocastMlpExtractor(28, dict(pi=[32, 32], vf=[32, 32]), torch.nn.SiLU)
    fast.load_state_dict(plain.state_dict())
    x = torch.randn(64, 28)
    for a, b in zip(plain(x), fast(x)):
        assert torch.equal(a, b)
    fast.bf16_actor = fast.bf16_critic = True
    for a, b in zip(plain(x), fast(x)):
        assert b.dtype == torch.float32 and not torch.equal(a, b)
        torch.testing.assert_close(b, a, rtol=0.05, atol=0.02)


def test_the_fast_path_refuses_what_it_cannot_run_instead_of_falling_back():
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from ferl_drake.training.fast import FastPathError, FerlPolicy
    from ferl_drake.training.train import make_env

    with pytest.raises(ValueError, match="sync_steps and batch_threads"):
        FastPPO(FerlPolicy, DummyVecEnv([lambda: make_env("rl", {})]), sync_steps=0)
    venv = VecNormalize(DummyVecEnv([lambda: make_env("rl", {})]), norm_reward=False)
    model = FastPPO(FerlPolicy, venv, n_steps=8, batch_size=8, sync_steps=4, device="cpu")
    assert model.sync_steps == 4
    with pytest.raises(FastPathError, match="a SplitVecEnv inside the VecNormalize"):
        model.learn(8)
    venv.close()


def mirror_run(weight, spy, steps=512):
    """A tiny ferl_varied run with the mirror loss whose update is ``spy(model, train)``."""
    c = tiny("ferl_varied", steps=steps, **{
        "hyperparameters.mirror_loss": weight, "runtime.sync_steps": 8,
        "hyperparameters.buffer_size": 512, "hyperparameters.batch_size": 128,
        "hyperparameters.learning_rate_schedule": "constant"})
    venv = build_venv(c, c.seed)
    try:
        model = build_model(c, venv)
        assert model.mirror and model.mirror_loss == weight
        original = model.train
        model.train = lambda: spy(model, original)
        model.learn(total_timesteps=steps)  # 128 steps an env: three feedforward states or more
        return venv.obs_rms
    finally:
        venv.close()


def symmetry_error(model, rollout) -> float:
    """mean ‖μ(s) − M_a μ(M_o s)‖² over a rollout's (steps, envs, 28) normalized observations:
    what the mirror loss weighs."""
    from ferl_drake.control.observation import mirror_action

    with torch.no_grad():
        obs = rollout.reshape(-1, 28)
        mirrored = model.mirror_normalized(rollout).reshape(-1, 28)
        mean = model.policy.get_distribution(torch.as_tensor(obs)).distribution.mean.numpy()
        m = model.policy.get_distribution(torch.as_tensor(mirrored)).distribution.mean.numpy()
    return float(np.mean(np.sum((mean - mirror_action(m)) ** 2, axis=1)))


def snapshot(model):
    """The policy's parameters, its optimizer's state and numpy's RNG (the minibatch draw)."""
    p = model.policy
    return ({k: v.clone() for k, v in p.state_dict().items()},
            copy.deepcopy(p.optimizer.state_dict()), np.random.get_state())


def restore(model, state):
    model.policy.load_state_dict(state[0])
    model.policy.optimizer.load_state_dict(state[1])
    np.random.set_state(state[2])


def test_mirror_loss_update_is_sb3s_update_plus_the_symmetry_term():
    """With a vanishing weight, FastPPO's mirror-loss update is SB3's PPO.train: the same
    minibatches, losses, KL, clipping and step (run from the same state and random draws)."""
    from stable_baselines3 import PPO

    results = []

    def spy(model, own):
        state = snapshot(model)
        own()
        mine = snapshot(model)[0]
        restore(model, state)
        PPO.train(model)
        results.append((state[0], mine, snapshot(model)[0]))

    mirror_run(1e-12, spy)
    (before, mine, sb3), = results
    moved = sum(float((sb3[k] - before[k]).norm() ** 2) for k in before) ** 0.5
    apart = sum(float((mine[k] - sb3[k]).norm() ** 2) for k in before) ** 0.5
    assert moved > 1e-2 and apart < 1e-5 * moved


def test_mirror_loss_pulls_the_policy_towards_its_mirror_image():
    """The term does what it is for: from the same rollout, the weighted update leaves the
    policy far nearer its own mirror image than PPO's update alone; and the statistics stay
    mirror-symmetric, the feedforward state read back and moved half a cycle on, so the
    mirror of a normalized observation is exact."""
    from ferl_drake.control.observation import MIRROR_OBS_INDEX, MIRROR_OBS_SIGN, OBS

    seen = []

    def spy(model, own):
        state = snapshot(model)
        rollout = model.rollout_buffer.observations.copy()  # SB3's update flattens it
        before = symmetry_error(model, rollout)
        model.mirror_loss = 0.0
        rb = model.rollout_buffer
        arrays = {k: getattr(rb, k).copy() for k in (
            "observations", "actions", "rewards", "returns", "episode_starts", "values",
            "log_probs", "advantages")}
        own()  # PPO's update alone
        plain = symmetry_error(model, rollout)
        model.mirror_loss = 100.0
        for k, v in arrays.items():
            setattr(rb, k, v)
        rb.generator_ready = False
        restore(model, state)
        own()
        seen.append((before, plain, symmetry_error(model, rollout), rollout,
                     model.mirror_normalized(rollout), model._kp_stats.copy()))

    rms = mirror_run(100.0, spy)
    (before, plain, weighted, obs, mirrored, kp_stats), = seen
    assert plain > before > weighted and weighted < 0.5 * plain  # measured: 0.19 of plain
    for i, j in enumerate(MIRROR_OBS_INDEX):
        if i != OBS["k_p"]:
            np.testing.assert_allclose(rms.mean[i], MIRROR_OBS_SIGN[i] * rms.mean[j], atol=1e-9)
            np.testing.assert_allclose(rms.var[i], rms.var[j], rtol=1e-9)
    other = MIRROR_OBS_INDEX != np.arange(28)
    np.testing.assert_array_equal(mirrored[..., other],
                                  (obs[..., MIRROR_OBS_INDEX] * MIRROR_OBS_SIGN)[..., other])
    i, scale = OBS["k_p"], np.sqrt(kp_stats[:, 1:] + 1e-8)
    k = obs[..., i] * scale + kp_stats[:, :1]
    np.testing.assert_allclose(k, np.rint(k), atol=1e-4)  # the raw states 0..3 read back
    assert len(set(np.rint(k).ravel())) >= 3
    np.testing.assert_allclose(mirrored[..., i] * scale + kp_stats[:, :1],
                               np.mod(np.rint(k) + 2, 4), atol=1e-4)


def test_runs_written_before_the_mirror_loss_still_load():
    """hyperparameters.mirror_augmentation, retired: off (what every run before wrote) loads;
    on names its successor."""
    from ferl_drake.training.config import from_dict

    assert from_dict({"hyperparameters": {"mirror_augmentation": False}}).hyperparameters \
        == TrainConfig().hyperparameters
    with pytest.raises(ConfigError, match="mirror_augmentation was replaced by "
                                          "hyperparameters.mirror_loss"):
        from_dict({"hyperparameters": {"mirror_augmentation": True}})


def test_mirror_loss_is_ranger_maxs_and_the_fast_paths():
    with pytest.raises(ConfigError, match="mirror_loss must be >= 0"):
        tiny("ferl_varied", **{"hyperparameters.mirror_loss": -1.0})
    with pytest.raises(ValueError, match="mirror_loss must be a finite number"):
        FastPPO("MlpPolicy", "Pendulum-v1", mirror_loss=float("nan"))
    with pytest.raises(ConfigError, match="mirror_loss needs the fast path"):
        tiny("ferl_varied", **{"hyperparameters.mirror_loss": 4.0,
                               "runtime.fast_path": False})
    with pytest.raises(ConfigError, match="mirror_loss knows Ranger Max's mirror"):
        tiny("ferl_varied", **{"hyperparameters.mirror_loss": 4.0,
                               "env.robot": "quadruped"})


# -- ML-Agents' PPO loss and schedules (the paper's trainer; the robust candidate N) ----------
def test_ml_agents_surrogate_clips_each_dimension_on_its_own():
    """ML-Agents' trust_region_policy_loss: one dimension is SB3's joint surrogate; inside the
    clip it is −mean_d(r_d A); a dimension past its clip (in the advantage's direction) gets
    no gradient while the others keep theirs, where SB3 clips the joint ratio's product."""
    from ferl_drake.training.fast import ml_agents_policy_loss

    adv = torch.tensor([1.0, -2.0, 0.5])
    old = torch.log(torch.tensor([[0.3], [0.2], [0.5]]))
    new = torch.log(torch.tensor([[0.33], [0.19], [0.9]]))
    r = torch.exp(new - old).flatten()
    sb3 = -torch.min(adv * r, adv * torch.clamp(r, 0.8, 1.2)).mean()
    assert torch.isclose(ml_agents_policy_loss(adv, new, old, 0.2), sb3)

    old2 = torch.zeros(3, 2)
    new2 = torch.log(torch.tensor([[1.1, 0.95], [1.05, 1.0], [0.9, 1.15]]))
    ratio = torch.exp(new2)
    inside = -(adv[:, None] * ratio).mean()
    assert torch.isclose(ml_agents_policy_loss(adv, new2, old2, 0.2), inside)

    # row 0: dimension 0 past 1 + ε with A > 0 (no gradient), dimension 1 inside
    new3 = torch.log(torch.tensor([[1.5, 1.1]])).requires_grad_()
    ml_agents_policy_loss(torch.tensor([1.0]), new3, torch.zeros(1, 2), 0.2).backward()
    assert new3.grad[0, 0] == 0 and new3.grad[0, 1] < 0
    # the joint ratio 1.65 is past the clip too: SB3's surrogate has no gradient at all
    joint = new3.detach().sum(1).requires_grad_()
    (-torch.min(torch.exp(joint), torch.clamp(torch.exp(joint), 0.8, 1.2))).sum().backward()
    assert joint.grad[0] == 0


def test_ml_agents_schedules_decay_beta_and_epsilon_to_its_floors():
    from ferl_drake.training.config import ML_AGENTS_FLOORS
    from ferl_drake.training.train import decayed_schedule

    beta = decayed_schedule(0.005, ML_AGENTS_FLOORS["beta"])
    eps = decayed_schedule(0.2, ML_AGENTS_FLOORS["epsilon"])
    assert (beta(1.0), eps(1.0)) == (0.005, 0.2)
    assert beta(0.0) == pytest.approx(1e-5) and eps(0.0) == pytest.approx(0.1)
    assert eps(0.5) == pytest.approx(0.15) and beta(-0.1) == pytest.approx(1e-5)


def test_at_the_rollouts_policy_ml_agents_policy_step_is_sb3s_over_the_dimensions():
    """At the rollout's own policy (every r_d = 1) ML-Agents' surrogate and entropy bonus have
    1/D of SB3's gradient on the actor (the mean over D dimensions where SB3 sums them), and
    the per-dimension log-probabilities FastPPO keeps sum to the buffer's."""
    seen = []

    def spy(model, own):
        rb = model.rollout_buffer
        n = rb.buffer_size * rb.n_envs
        obs = torch.as_tensor(rb.observations.swapaxes(0, 1).reshape(n, -1))
        act = torch.as_tensor(rb.actions.swapaxes(0, 1).reshape(n, -1))
        per_dim = model.log_probs_per_dimension(obs, act)
        seen.append((per_dim.sum(1).numpy(), rb.log_probs.swapaxes(0, 1).reshape(n).copy()))
        adv = torch.as_tensor(rb.advantages.swapaxes(0, 1).reshape(n))
        grads = []
        for loss_of in (sb3_actor_loss, ml_agents_actor_loss):
            model.policy.zero_grad()
            loss_of(model, obs, act, adv, per_dim).backward()
            grads.append(torch.cat([q.grad.flatten() for q in actor_parameters(model)]))
        seen.append((grads[0], grads[1], act.shape[1]))
        own()

    run_with(spy, {"hyperparameters.ppo_loss": "ml-agents"})
    assert len(seen) == 4  # two updates
    for (summed, stored), (sb3, ml, dims) in zip(seen[::2], seen[1::2]):
        np.testing.assert_allclose(summed, stored, rtol=1e-5, atol=1e-5)
        assert dims == 9 and sb3.norm() > 0
        torch.testing.assert_close(ml, sb3 / dims, rtol=1e-4, atol=1e-7)


def actor_parameters(model):
    p = model.policy
    return [*p.mlp_extractor.policy_net.parameters(), *p.action_net.parameters(), p.log_std]


def sb3_actor_loss(model, obs, act, adv, per_dim):
    dist = model.policy.get_distribution(obs)
    ratio = torch.exp(dist.log_prob(act) - per_dim.sum(1))
    surrogate = -torch.min(adv * ratio, adv * torch.clamp(ratio, 0.8, 1.2)).mean()
    return surrogate - model.ent_coef * dist.entropy().mean()


def ml_agents_actor_loss(model, obs, act, adv, per_dim):
    from ferl_drake.training.fast import ml_agents_policy_loss

    dist = model.policy.get_distribution(obs)
    surrogate = ml_agents_policy_loss(adv, dist.distribution.log_prob(act), per_dim, 0.2)
    return surrogate - model.ent_coef * dist.distribution.entropy().mean(1).mean()


def run_with(spy, changes, steps=512):
    """A tiny ferl_varied run (fast path, 2 updates) whose update is ``spy(model, train)``."""
    c = tiny("ferl_varied", steps=steps, **{
        "runtime.sync_steps": 8, "hyperparameters.buffer_size": 256,
        "hyperparameters.batch_size": 128, **changes})
    venv = build_venv(c, c.seed)
    try:
        model = build_model(c, venv)
        original = model.train
        model.train = lambda: spy(model, original)
        model.learn(total_timesteps=steps)
        return model
    finally:
        venv.close()


def test_ml_agents_schedules_set_beta_and_epsilon_before_each_update():
    """The linear schedules: each update's β and ε are ML-Agents' decayed values at the
    progress of that update (SB3's progress_remaining, which the learning rate follows too),
    and the ML-Agents loss's update moves the policy."""
    seen = []

    def spy(model, own):
        before = {k: v.clone() for k, v in model.policy.state_dict().items()}
        own()
        p = model._current_progress_remaining
        moved = sum(float((model.policy.state_dict()[k] - v).norm()) for k, v in before.items())
        seen.append((p, model.ent_coef, model.clip_range(p), moved))

    run_with(spy, {"hyperparameters.ppo_loss": "ml-agents",
                   "hyperparameters.beta_schedule": "linear",
                   "hyperparameters.epsilon_schedule": "linear",
                   "hyperparameters.learning_rate_schedule": "constant"})
    # each update follows its rollout: after 256 and 512 of 512 steps (ML-Agents' global
    # step at its update, too)
    assert [round(s[0], 6) for s in seen] == [0.5, 0.0]
    for p, beta, eps, moved in seen:
        assert beta == pytest.approx(1e-5 + (0.005 - 1e-5) * p)
        assert eps == pytest.approx(0.1 + 0.1 * p)
        assert moved > 0


def test_ml_agents_loss_and_schedules_are_checked():
    with pytest.raises(ConfigError, match="ppo_loss must be one of sb3, ml-agents"):
        tiny("ferl_varied", **{"hyperparameters.ppo_loss": "cleanrl"})
    with pytest.raises(ConfigError, match="beta_schedule and epsilon_schedule must be"):
        tiny("ferl_varied", **{"hyperparameters.beta_schedule": "cosine"})
    with pytest.raises(ConfigError, match="decays epsilon to 0.1: epsilon must be at least"):
        tiny("ferl_varied", **{"hyperparameters.epsilon_schedule": "linear",
                               "hyperparameters.epsilon": 0.05})
    with pytest.raises(ConfigError, match="ml-agents and beta_schedule linear need the fast"):
        tiny("ferl_varied", **{"hyperparameters.ppo_loss": "ml-agents",
                               "runtime.fast_path": False})
    with pytest.raises(ValueError, match="ppo_loss must be one of"):
        FastPPO("MlpPolicy", "Pendulum-v1", ppo_loss="ML-Agents")


def test_adam_eps_and_the_gradient_clip_reach_the_update(monkeypatch):
    """SB3's Adam ε and clip by default; ML-Agents' (ε 1e-8, no clip: max_grad_norm 0) when
    the config asks: the optimizer's ε, and the norm every update's clip is given."""
    real = torch.nn.utils.clip_grad_norm_
    for changes, eps, clip in (({}, 1e-5, 0.5),
                               ({"hyperparameters.adam_eps": 1e-8,
                                 "hyperparameters.max_grad_norm": 0}, 1e-8, float("inf"))):
        given = []
        monkeypatch.setattr(torch.nn.utils, "clip_grad_norm_",
                            lambda params, max_norm, given=given, **kw:
                            given.append(max_norm) or real(params, max_norm, **kw))
        model = run_with(lambda model, own: own(), changes)
        assert model.policy.optimizer.param_groups[0]["eps"] == eps
        assert given and set(given) == {clip}
    with pytest.raises(ConfigError, match=r"adam_eps must be in \(0, 1e-3\]"):
        tiny("ferl_varied", **{"hyperparameters.adam_eps": 0.0})
    with pytest.raises(ConfigError, match="max_grad_norm must be >= 0"):
        tiny("ferl_varied", **{"hyperparameters.max_grad_norm": -1.0})
