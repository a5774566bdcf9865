"""`ferl sweep`: case × seed runs as Ray Tune trials on local Ray, resumable after a kill."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import strict_loads

from ferl_drake.training.config import ConfigError
from ferl_drake.training.sweep import SweepError, SweepSpec, carry, sweep, trial_status

FERL = [sys.executable, "-m", "ferl_drake.cli"]
TINY = ["runtime.n_envs=2", "runtime.env_processes=1", "runtime.torch_threads=1",
        "runtime.checkpoint_interval=256", "hyperparameters.buffer_size=256",
        "hyperparameters.batch_size=64", "network_settings.hidden_units=32",
        "network_settings.num_layers=2"]


def test_spec_and_folders_are_checked_before_anything_starts(tmp_path):
    with pytest.raises(SweepError, match="cases must be some of"):
        SweepSpec(("walk",), (0,))
    with pytest.raises(SweepError, match="seeds must be whole numbers >= 0"):
        SweepSpec(("rl",), (-1,))
    with pytest.raises(SweepError, match="must not repeat"):
        SweepSpec(("rl", "rl"), (0,))
    spec = SweepSpec(("rl",), (0,), {"hyperparameters.bacth_size": 64})
    with pytest.raises(ConfigError, match="bacth_size"):
        sweep(spec, tmp_path / "new")
    assert not (tmp_path / "new").exists()  # nothing made for a bad config
    with pytest.raises(SweepError, match="exists; continue it with `ferl sweep --resume"):
        sweep(SweepSpec(("rl",), (0,)), tmp_path)
    with pytest.raises(SweepError, match="is not a sweep folder"):
        sweep(None, tmp_path, resume_sweep=True)
    (tmp_path / "sweep.json").write_text('{"schema": "something else"}')
    with pytest.raises(SweepError, match="not a ferl_drake.sweep.v1 sweep spec"):
        sweep(None, tmp_path, resume_sweep=True)
    spec = SweepSpec(("rl", "ferl_fixed"), (0, 2), {"max_steps": 512})
    assert spec.trials() == [("rl", 0), ("rl", 2), ("ferl_fixed", 0), ("ferl_fixed", 2)]
    c = spec.config("ferl_fixed", 2)
    assert (c.case, c.seed, c.max_steps) == ("ferl_fixed", 2, 512)
    assert SweepSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec


def test_a_trial_not_started_has_null_figures_and_dashes_in_the_summary(tmp_path, capsys):
    """A trial with no curve yet: strict JSON null (not NaN, which jq and JSON.parse refuse)
    in summary.json, a dash in summary.md; a trial with curves keeps its figures."""
    from ferl_drake.training.sweep import summary_row, write_summary

    spec = SweepSpec(("rl", "ferl_fixed"), (0,), {"max_steps": 512})
    run = tmp_path / "ferl_fixed_s0"
    run.mkdir()
    (run / "curves.csv").write_text("timesteps,ep_rew_mean,ep_len_mean,ep_vx_mean,wall_time_s\n"
                                    "256,12.5,40,0.25,2.0\n")
    rows = [summary_row(tmp_path / "rl_s0", spec.config("rl", 0)),
            summary_row(run, spec.config("ferl_fixed", 0))]
    write_summary(tmp_path, rows)
    saved = strict_loads((tmp_path / "summary.json").read_text())
    assert saved[0]["mean_return"] is None and saved[0]["steps_per_s"] is None
    assert saved[1]["mean_return"] == 12.5 and saved[1]["steps_per_s"] == 128
    table = (tmp_path / "summary.md").read_text()
    assert "nan" not in table and "| — | — | — | — |" in table
    assert "| 12 | 40 | 0.25 | 128 |" in table


def _curve_steps(run: Path) -> list[int]:
    with open(run / "curves.csv", newline="") as f:
        return [int(r["timesteps"]) for r in csv.DictReader(f)]


def test_two_trials_on_local_ray_resume_after_the_sweep_is_killed(tmp_path):
    out = tmp_path / "sweep"
    args = FERL + ["sweep", "--cases", "rl", "ferl_fixed", "--seeds", "0", "--out", str(out),
                   "--steps", "1024"] + [a for kv in TINY for a in ("--set", kv)]
    log = open(tmp_path / "first.log", "w")
    p = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.time() + 240
    while not list(out.glob("*/checkpoints/step_*")):
        assert p.poll() is None, (tmp_path / "first.log").read_text()[-3000:]
        assert time.time() < deadline, "no checkpoint within 240 s"
        time.sleep(0.1)
    os.killpg(p.pid, signal.SIGKILL)  # the driver, local Ray and the trials with it
    p.wait()
    killed = {r.name: _curve_steps(r)[-1] if (r / "curves.csv").is_file() else 0
              for r in out.iterdir() if r.is_dir() and r.name != "tune"}
    assert min(killed.values()) < 1024, killed  # the kill came mid-run

    # Carried to another machine mid-sweep: the newest checkpoint of each started trial (and
    # the kept early one), resumable there at the same step; nothing else of its folders.
    carried = tmp_path / "carried"
    rows = carry(out, carried, keep_steps=(256,))
    assert [r["trial"] for r in rows] == ["rl_s0", "ferl_fixed_s0"]
    for r in rows:
        if r["status"] == "new":
            assert not (carried / r["trial"]).exists()
            continue
        assert r["status"] == "resumable"
        assert trial_status(carried / r["trial"], 1024) == trial_status(out / r["trial"], 1024)
        names = sorted(p.name for p in (carried / r["trial"] / "checkpoints").iterdir())
        newest = f"step_{r['steps']:09d}"
        assert names == sorted({newest, "step_000000256", "latest.json"}), names
        assert not (carried / r["trial"] / "tb").exists()
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("not a carry")
    with pytest.raises(SweepError, match="not empty and not a carry"):
        carry(out, other)

    r = subprocess.run(FERL + ["sweep", "--resume", str(out)], capture_output=True, text=True,
                       timeout=400)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    rows = json.loads((out / "summary.json").read_text())
    assert [(x["trial"], x["status"], x["steps"]) for x in rows] == [
        ("rl_s0", "done", 1024), ("ferl_fixed_s0", "done", 1024)]
    for trial in ("rl_s0", "ferl_fixed_s0"):
        run = out / trial
        assert _curve_steps(run) == list(range(256, 1025, 256))  # one row per update, no repeats
        assert (run / "policy.pt").is_file()
    assert "| rl_s0 | done | 1,024 / 1,024 |" in (out / "summary.md").read_text()
    experiments = sorted((out / "tune").glob("experiment_state-*.json"))
    again = subprocess.run(FERL + ["sweep", "--resume", str(out)], capture_output=True,
                           text=True, timeout=120)
    assert again.returncode == 0, again.stderr[-3000:]
    assert sorted((out / "tune").glob("experiment_state-*.json")) == experiments  # no trial ran
    assert json.loads((out / "summary.json").read_text()) == rows
    # The run record names the sweep, not the Ray worker that ran the trial.
    command = json.loads((out / "rl_s0" / "run.json").read_text())["command"]
    assert "sweep" in command and str(out) in command
    # Carried again when finished: the policies replace the checkpoints, and on the other
    # machine the carry is a finished sweep.
    assert [r["status"] for r in carry(out, carried)] == ["done", "done"]
    assert sorted(p.name for p in (carried / "rl_s0").iterdir()) == [
        "config.yaml", "curves.csv", "policy.pt", "run.json"]
    assert trial_status(carried / "ferl_fixed_s0", 1024) == ("done", 1024)
    # A finished run carried without its checkpoints (their MBs) is still done.
    shutil.rmtree(out / "rl_s0" / "checkpoints")
    assert trial_status(out / "rl_s0", 1024) == ("done", 1024)
    assert trial_status(out / "rl_s0", 2048)[0] == "new"  # its policy is short of more steps
