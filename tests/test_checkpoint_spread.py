"""analysis/checkpoint_spread.py: which checkpoints it measures, that a measured checkpoint is
the exported policy's evaluation, and the rule written before the run (docs/falls.md)."""

import pytest
from conftest import analysis_script

from ferl_drake.training.config import TrainConfig


def _run(tmp_path, steps=768):
    from ferl_drake.training.train import train

    config = TrainConfig().replace(**{
        "case": "ferl_fixed", "max_steps": steps, "runtime.n_envs": 4,
        "runtime.env_processes": 1, "runtime.torch_threads": 1,
        "runtime.checkpoint_interval": 256, "runtime.keep_checkpoints": 3,
        "hyperparameters.buffer_size": 256, "hyperparameters.batch_size": 64,
        "network_settings.hidden_units": 32, "network_settings.num_layers": 2})
    return train(config, tmp_path / "run", progress=False)


def test_it_measures_the_newest_three_checkpoints_and_refuses_a_run_with_fewer(tmp_path):
    m = analysis_script("checkpoint_spread")
    ckpts = tmp_path / "run" / "checkpoints"
    for step in (256, 2_457_600, 7_372_800, 7_782_400, 8_000_000):
        (ckpts / f"step_{step:09d}").mkdir(parents=True)
    (ckpts / "latest.json").write_text("{}")
    assert [p.name for p in m.last_checkpoints(tmp_path / "run")] == \
        ["step_007372800", "step_007782400", "step_008000000"]
    with pytest.raises(SystemExit, match="needs 3 checkpoints .* has 0"):
        m.last_checkpoints(tmp_path / "nothing")


def test_a_measured_checkpoint_is_its_exported_policy_on_the_validation_seeds(tmp_path):
    from ferl_drake.evaluation.evaluate import evaluate

    m = analysis_script("checkpoint_spread")
    run = _run(tmp_path)
    folders = m.last_checkpoints(run)
    assert [f.name for f in folders] == ["step_000000256", "step_000000512", "step_000000768"]
    got = m.measure(folders[-1], episodes=2)
    ev = evaluate(run / "policy.pt", 2, m.VALIDATION_SEED)  # the run's final policy file
    assert got["timesteps"] == 768 and got["episodes"] == 2 and got["seed"] == 50_000
    assert got["falls"] == round(ev.fall_rate * 2) and got["gaits"] == ev.gait_share
    assert got["steady_vx"] == pytest.approx(ev.steady_vx, nan_ok=True)
    assert got["plant_step"] == 0.01


def _runs(*falls_per_run, episodes=100):
    return {f"run{i}": {"measured": i, "checkpoints": [
        {"timesteps": 7_000_000 + j, "episodes": episodes, "seed": 50_000, "falls": k,
         "sim_errors": 0, "gaits": {"run": 1.0}, "steady_vx": 3.5, "plant_step": 0.01}
        for j, k in enumerate(falls)]} for i, falls in enumerate(falls_per_run)}


def test_the_rule_registers_h_at_two_of_the_first_three_runs_differing():
    m = analysis_script("checkpoint_spread")
    same, differ = (10, 11, 9), (2, 30, 10)
    assert m.spread(_runs(differ)["run0"]["checkpoints"])[2] < 0.05
    assert m.spread(_runs(same)["run0"]["checkpoints"])[2] > 0.5
    assert "registers candidate H" in m.verdict(_runs(differ, same, differ))
    assert "registers candidate H" in m.verdict(_runs(differ, differ))
    assert "not pursued" in m.verdict(_runs(same, same))  # a third cannot make it two
    assert "not pursued" in m.verdict(_runs(same, differ, same, differ))  # only the first 3
    assert m.verdict(_runs(differ)).startswith("open")
    partial = _runs(differ, differ)
    partial["run1"]["checkpoints"].pop()  # still measuring: not counted yet
    assert m.verdict(partial).startswith("open: 1 of 1")
    text = m.table(partial)
    assert "measuring (2 of 3)" in text and "| run0 | 7,000,000 | 2 % (" in text
