"""The evaluation protocol's statistics and its per-episode gait classes."""

import json

import numpy as np
import pytest
from conftest import strict_loads

from ferl_drake.evaluation.evaluate import (
    EVAL_SEED,
    SIM_TO_SIM,
    bootstrap_mean,
    evaluate,
    evaluate_variant,
    wilson,
)


def test_wilson_interval_matches_known_values():
    lo, hi = wilson(5, 10)
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    lo, hi = wilson(0, 50)
    assert lo == 0.0 and hi == pytest.approx(0.0713, abs=1e-4)  # no fall is not "0 %"
    assert wilson(50, 50)[1] == 1.0 and wilson(50, 50)[0] == pytest.approx(0.9287, abs=1e-4)


def test_bootstrap_interval_covers_the_mean_and_shrinks_with_n():
    rng = np.random.default_rng(0)
    small, large = rng.normal(2.0, 0.5, 20), rng.normal(2.0, 0.5, 500)
    for x in (small, large):
        lo, hi = bootstrap_mean(x)
        assert lo < x.mean() < hi
    assert np.diff(bootstrap_mean(large)) < np.diff(bootstrap_mean(small))


def test_evaluation_classifies_every_episode_on_disjoint_seeds():
    """The feedforward alone (a zero policy) falls at ~1.6 s after alternating steps: every
    episode is a fall, its steps before it alternate, and the intervals say how sure."""
    from conftest import random_policy

    pf = random_policy(act_dim=8, case="ferl_fixed")
    pf.state_dict = {k: np.zeros_like(v) for k, v in pf.state_dict.items()}
    ev = evaluate(pf, episodes=3)
    assert ev.seed == EVAL_SEED >= 10_000 and ev.episodes == 3
    assert ev.fall_rate == 1.0 and ev.fall_ci == pytest.approx(wilson(3, 3))
    assert sum(ev.gait_share.values()) == pytest.approx(1.0)
    assert ev.vx_ci[0] <= ev.mean_vx <= ev.vx_ci[1]
    assert ev.t_step_percentiles[2] == pytest.approx(0.4)  # the fixed period
    # Every episode falls before 2.5 s: none has a steady part, and the speed says so.
    assert ev.steady_episodes == 0 and np.isnan(ev.steady_vx)
    # one fall time per fall, each the episode's length (the feedforward alone: ~1.6 s)
    assert len(ev.fall_times) == 3 and all(0.5 < t < 2.5 for t in ev.fall_times)
    assert np.mean(ev.fall_times) == pytest.approx(ev.mean_length * 0.01)
    heavy = evaluate_variant(pf, "torso mass +10 %", episodes=2)
    assert heavy.variant["domain"] == {"torso_mass_scale": 1.1}
    with pytest.raises(ValueError, match="unknown variant"):
        evaluate_variant(pf, "moon gravity")
    assert "sap" in SIM_TO_SIM and "0.005 s plant step" in SIM_TO_SIM


def test_the_steady_speed_leaves_out_the_start_from_rest():
    """A shipped runner starts from standing: its speed after 2 s is above its episode mean."""
    from ferl_drake.resources import shipped_policy

    ev = evaluate(shipped_policy("ferl_varied_v2_ds0_s0_8M"), episodes=2)
    assert 1 <= ev.steady_episodes <= 2  # those that last 2.5 s
    assert ev.steady_vx > ev.mean_vx + 0.2


def test_ferl_evaluate_prints_a_table_or_json_and_takes_a_manifest_name(capsys, tmp_path):
    from ferl_drake import cli

    assert cli.main(["evaluate", "ferl_varied_v2_ds0_s2_8M", "--episodes", "1",
                     "--no-progress", "--json", str(tmp_path / "e.json")]) == 0
    out = capsys.readouterr().out
    assert "falls" in out and "Wilson 95 %" in out and "unit quaternion" in out
    assert "plant step 0.01 s, lagged contact" in out  # the plant the policy ran in
    assert json.loads((tmp_path / "e.json").read_text())["episodes"] == 1
    assert cli.main(["evaluate", "ferl_varied_v2_ds0_s2_8M", "--episodes", "1",
                     "--no-progress", "--json", "-", "--variant", "step-0.005"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["variant"]["time_step"] == 0.005 and d["plant"]["time_step"] == 0.005


def test_json_a_user_gets_is_strict_with_null_for_what_is_undefined():
    """strict_json writes a non-finite number as null, numpy numbers and arrays as plain
    ones; a value that is neither raises rather than being written as something else."""
    from ferl_drake import atomic

    data = {"nan": float("nan"), "inf": np.float32("inf"), "n": np.int64(3),
            "a": np.array([1.5, np.nan]), "t": (0.25, float("-inf")), "s": "NaN", "b": True}
    d = strict_loads(atomic.strict_json(data))
    assert d == {"nan": None, "inf": None, "n": 3, "a": [1.5, None], "t": [0.25, None],
                 "s": "NaN", "b": True}
    assert type(d["n"]) is int
    with pytest.raises(TypeError):
        atomic.strict_json({"x": object()})


def test_simulation_errors_are_counted_not_hidden():
    from ferl_drake.evaluation.evaluate import Evaluation, summary_table

    ev = Evaluation(episodes=2, seed=0, mean_return=1.0, return_ci=(0, 2), std_return=0,
                    mean_length=1, mean_vx=float("nan"), vx_ci=(0, 0), steady_vx=float("nan"),
                    steady_vx_ci=(0, 0), steady_episodes=0, fall_rate=0.0, fall_ci=(0, 0.8),
                    gait_share={"stand": 1.0}, touchdowns_per_s=(0, 0), alternation=0.0,
                    touchdowns_per_stride=float("nan"), mean_t_step=0.4,
                    t_step_percentiles=(0.4,) * 5, sim_errors=2)
    text = summary_table(ev)
    assert "2 episodes ended on one" in text and "nan" not in text


def test_the_one_episode_loop_is_what_evaluate_counts():
    """run_episodes is the loop evaluate, the falls study and users share: its episodes' falls
    and lengths are evaluate's."""
    from ferl_drake.evaluation.episodes import run_episodes

    name = "ferl_varied_v2_ds0_s0_2.4M"
    eps = list(run_episodes(name, range(EVAL_SEED, EVAL_SEED + 3), max_episode_steps=300))
    ev = evaluate(name, episodes=3)
    assert [e.seed for e in eps] == [EVAL_SEED, EVAL_SEED + 1, EVAL_SEED + 2]
    falls_300 = [e.terminated for e in eps]
    assert sum(falls_300) <= round(ev.fall_rate * 3)  # a fall within 3 s is a fall within 10 s
    assert all(e.steps == 300 or e.terminated for e in eps)


def test_the_one_loop_acts_as_told_in_an_env_it_is_lent():
    """act= replaces the deterministic action: the runner stays up for 3 s, its feedforward
    alone (a zero action) and both bounds fall; env= is reused, left open with its own
    length, and takes no env options."""
    import numpy as np

    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.env import RangerMaxEnv
    from ferl_drake.evaluation.episodes import run_episodes
    from ferl_drake.resources import shipped_policy

    pf = PolicyFile.load(shipped_policy("ferl_varied_v2_ds0_s0_8M"))
    env = RangerMaxEnv(policy=pf, contact_info=False)
    seeds, seen = range(EVAL_SEED, EVAL_SEED + 2), []

    def recorded(e, obs):
        seen.append(obs)
        return e.policy_action(obs)

    mine = [(e.steps, e.terminated)
            for e in run_episodes(pf, seeds, act=recorded, env=env, max_episode_steps=300)]
    assert env.max_episode_steps == 1000  # given back
    again = [(e.steps, e.terminated)
             for e in run_episodes(pf, seeds, env=env, max_episode_steps=300)]
    assert mine == again == [(300, False)] * 2 and len(seen) == 600
    for v in (-1.0, 0.0, 1.0):
        a = np.full(env.action_space.shape, v, np.float32)
        assert all(e.terminated and e.steps < 300 for e in run_episodes(
            pf, seeds, act=lambda e, o, a=a: a, env=env, max_episode_steps=300))
    with pytest.raises(ValueError, match="no env options"):
        next(run_episodes(pf, seeds, env=env, domain=None))
    with pytest.raises(ValueError, match="whole number"):  # refused before an env is made
        next(run_episodes(pf, seeds, max_episode_steps=0))
    env.close()


def test_episodes_of_another_length_for_the_long_run_criterion(capsys):
    """--seconds sets each episode's length (the robust setting's 60-s episodes): a runner's
    episodes last up to that and no longer; a bad length is one line, rc 2."""
    from ferl_drake import cli
    from ferl_drake.resources import shipped_policy

    ev = evaluate(shipped_policy("ferl_varied_v2_ds0_s0_8M"), episodes=2, seconds=0.5)
    assert ev.seconds == 0.5 and ev.mean_length <= 50 and ev.fall_rate == 0.0
    assert ev.steady_episodes == 0  # none lasts 2.5 s
    with pytest.raises(ValueError, match="seconds must be"):
        evaluate(shipped_policy("ferl_varied_v2_ds0_s0_8M"), episodes=1, seconds=0.0)
    assert cli.main(["evaluate", "ferl_varied_v2_ds0_s0_8M", "--episodes", "1", "--seconds",
                     "0.3", "--no-progress", "--json", "-"]) == 0
    d = strict_loads(capsys.readouterr().out)
    assert d["seconds"] == 0.3 and d["mean_length"] == 30
    # no episode reaches the steady window: its speed and interval are undefined, and null
    assert d["steady_episodes"] == 0 and d["steady_vx"] is None
    assert d["steady_vx_ci"] == [None, None] and d["return_ci"][0] is None
    with pytest.raises(SystemExit) as e:
        cli.main(["evaluate", "ferl_varied_v2_ds0_s0_8M", "--seconds", "-1"])
    assert e.value.code == 2
    assert "--seconds must be in" in capsys.readouterr().err


def test_episodes_shared_among_processes_give_the_one_loops_figures(capsys):
    """workers=2 runs each episode in a spawned process: every figure, the falls and the
    progress calls are those of the one loop (episodes carry nothing between them); a bad
    number of workers is refused (rc 2 and one line from the CLI)."""
    from ferl_drake import cli
    from ferl_drake.resources import shipped_policy

    pf = shipped_policy("ferl_varied_v2_ds0_s2_8M")
    one, two = [], []
    a = evaluate(pf, 3, 20_000, seconds=3.0, on_episode=lambda i, f: one.append((i, f)))
    b = evaluate(pf, 3, 20_000, seconds=3.0, on_episode=lambda i, f: two.append((i, f)),
                 workers=2)
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())  # NaN included
    assert [i for i, _ in two] == [0, 1, 2] and sorted(f for _, f in one) == \
        sorted(f for _, f in two)
    for bad in (0, True, 257, 1.5):
        with pytest.raises(ValueError, match="workers must be"):
            evaluate(pf, 1, workers=bad)
    with pytest.raises(SystemExit) as e:
        cli.main(["evaluate", "ferl_varied_v2_ds0_s2_8M", "--workers", "0"])
    assert e.value.code == 2 and "--workers must be a positive whole number" in \
        capsys.readouterr().err
