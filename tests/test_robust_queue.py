"""analysis/robust_queue.py: its registered items, where an item stands, and its judge."""

import json

import pytest
from conftest import analysis_script

from ferl_drake.training.config import load_config


def test_every_item_names_its_configs_case_and_seed():
    q = analysis_script("robust_queue")
    names = [name for name, _, _ in q.QUEUE]
    assert len(set(names)) == len(names)
    for name, config, seed in q.QUEUE:
        cfg = load_config(q.ROOT / config)
        assert name.startswith(f"{cfg.case}_v2_robust_") and name.endswith(f"_s{seed}")
        # the runner's settings are robust_<x>, ferl_fixed's robust_fixed_<x>, from one config
        suffix = config.removeprefix(f"configs/{cfg.case}_robust_").removesuffix(".yaml")
        fixed = "fixed_" if cfg.case == "ferl_fixed" else ""
        assert name == f"{cfg.case}_v2_robust_{fixed}{suffix}_s{seed}"


def test_an_item_moves_from_start_to_judged(tmp_path):
    q = analysis_script("robust_queue")
    name, root = "ferl_varied_v2_robust_x_s1", tmp_path
    assert q.state(name, root) == "start"
    (root / "models" / "resume" / name).mkdir(parents=True)
    assert q.state(name, root) == "carried"
    (root / "runs" / name / "checkpoints").mkdir(parents=True)
    (root / "runs" / name / "checkpoints" / "latest.json").write_text("{}")
    assert q.state(name, root) == "resume"  # runs/ is newer than the carry
    (root / "runs" / name / "policy.pt").write_bytes(b"")
    assert q.state(name, root) == "finished"
    (root / "models" / "policies").mkdir()
    (root / "models" / "policies" / f"{name}_8M.pt").write_bytes(b"")
    assert q.state(name, root) == "shipped"
    (root / "runs" / f"judge_{name}.done").touch()
    assert q.state(name, root) == "judged"
    # after a restart without runs/: judged where the judge's caches hold it
    (root / "runs" / f"judge_{name}.done").unlink()
    figures = root / "docs" / "figures"
    figures.mkdir(parents=True)
    caches = {"robust.json": {f"{name}_8M": {"blocks": []}},
              "evaluation.json": {f"{name}_8M|nominal": {}}, "falls.json": {}}
    for file, body in caches.items():
        (figures / file).write_text(json.dumps(body))
    assert q.state(name, root) == "shipped"  # its falls not measured yet
    (figures / "falls.json").write_text(json.dumps({f"{name}_8M": {}}))
    assert q.state(name, root) == "judged"


def test_the_queue_block_says_where_each_item_stands_in_git(tmp_path):
    """The block lists the queue in its order, each item as a clone sees it: runs/ (a run
    training, a finished one) is not in git."""
    q = analysis_script("robust_queue")
    queue = [("a_s0", "configs/a.yaml", 0), ("b_s1", "configs/b.yaml", 1),
             ("c_s0", "configs/c.yaml", 0), ("d_s2", "configs/d.yaml", 2)]
    (tmp_path / "models" / "policies").mkdir(parents=True)
    for name in ("a_s0", "b_s1"):
        (tmp_path / "models" / "policies" / f"{name}_8M.pt").write_bytes(b"")
    figures = tmp_path / "docs" / "figures"
    figures.mkdir(parents=True)
    for file, key in (("robust.json", "a_s0_8M"), ("evaluation.json", "a_s0_8M|nominal"),
                      ("falls.json", "a_s0_8M")):
        (figures / file).write_text(json.dumps({key: {"blocks": []}}))
    (tmp_path / "models" / "resume" / "c_s0").mkdir(parents=True)
    (tmp_path / "runs" / "d_s2" / "checkpoints").mkdir(parents=True)  # training: not in git
    (tmp_path / "runs" / "d_s2" / "checkpoints" / "latest.json").write_text("{}")
    rows = q.table(queue, tmp_path).splitlines()[2:]
    assert rows == ["| 1 | a_s0 | `configs/a.yaml` | 0 | judged |",
                    "| 2 | b_s1 | `configs/b.yaml` | 1 | shipped, its judge to run |",
                    "| 3 | c_s0 | `configs/c.yaml` | 0 | carried (models/resume), to resume |",
                    "| 4 | d_s2 | `configs/d.yaml` | 2 | to train |"]


def test_the_judge_and_the_training_commands(tmp_path):
    q = analysis_script("robust_queue")

    def steps(name):  # no run folder, whatever this checkout's runs/ holds
        return [" ".join(c[1:]) for c in q.judge_steps(name, runs=tmp_path)]

    k = steps("ferl_fixed_v2_robust_fixed_frictions_s1")
    assert k[0].startswith("analysis/robust.py") and "analysis/friction.py" in k
    assert "analysis/evaluation_table.py --only ferl_fixed_v2_robust_fixed_frictions_s1* " \
           "--missing --processes 2" in k
    assert k[-2:] == ["analysis/seed_spread.py", "analysis/doc_blocks.py"]
    other = steps("ferl_varied_v2_robust_long_s1")
    assert "analysis/friction.py" not in other and "analysis/speed_cap.py" not in other
    capped = steps("ferl_varied_v2_robust_capped_s0")
    assert "analysis/speed_cap.py" in capped and "analysis/friction.py" not in capped
    noise = steps("ferl_fixed_v2_robust_fixed_noise_s1")
    assert "analysis/action_noise.py" in noise and "analysis/action_noise.py" not in other
    assert "analysis/action_bounds.py" in noise and "analysis/action_bounds.py" not in other
    assert "analysis/falls.py ferl_varied_v2_robust_long_s1_8M" in other
    trainer = steps("ferl_varied_v2_robust_mlagents_s0")
    assert "analysis/action_noise.py" in trainer and "analysis/speed_cap.py" not in trainer
    adam = steps("ferl_varied_v2_robust_mlagents_adam_s0")
    assert "analysis/action_noise.py" in adam


def test_the_judge_reads_the_optimizer_while_the_run_keeps_a_checkpoint(tmp_path):
    q = analysis_script("robust_queue")
    first = [c[1:] for c in q.judge_steps("x_s0", runs=tmp_path)]
    assert not any("analysis/adam_regime.py" in c for c in first)
    (tmp_path / "x_s0" / "checkpoints").mkdir(parents=True)
    steps = [c[1:] for c in q.judge_steps("x_s0", runs=tmp_path)]
    assert steps[0] == ["analysis/adam_regime.py", "runs/x_s0"] and steps[1:] == first
    start = q.train_command("n_s1", "configs/c.yaml", 1, "start")
    assert start[-7:] == ["--config", "configs/c.yaml", "--seed", "1", "--out", "runs/n_s1",
                          "--no-progress"]
    for how in ("resume", "carried"):
        assert q.train_command("n_s1", "configs/c.yaml", 1, how)[-3:] == [
            "--resume", "runs/n_s1", "--no-progress"]


def test_the_loop_reads_the_queue_afresh_before_each_item(tmp_path):
    """An edit of QUEUE (a registration that adds or moves items) lands at the next item; the
    file's literal is parsed, never run."""
    q = analysis_script("robust_queue")
    assert q.read_queue() == q.QUEUE
    path = tmp_path / "queue.py"
    path.write_text('raise SystemExit("run")\n'
                    'QUEUE = [("a_s0", "c.yaml", 0), ("b_s0", "c.yaml", 0)]\n')
    handled = {"a_s0"}
    assert q.next_item(q.read_queue(path), handled) == ("b_s0", "c.yaml", 0)
    path.write_text('QUEUE = [("a_s0", "c.yaml", 0), ("n_s1", "d.yaml", 1), ("b_s0", "c.yaml", 0)]')
    assert q.next_item(q.read_queue(path), handled) == ("n_s1", "d.yaml", 1)
    assert q.next_item(q.read_queue(path), {"a_s0", "n_s1", "b_s0"}) is None
    path.write_text("OTHER = []")
    with pytest.raises(SystemExit, match="no QUEUE"):
        q.read_queue(path)


def test_a_judge_still_running_is_found_by_its_pid_file(tmp_path):
    """A queue started while an earlier queue's judge runs must not judge the same run again:
    runs/judge_NAME.pid names it while its process lives and its command line is that
    judge's; a stale file, another process or no file names none."""
    import os
    import subprocess
    import sys
    import time

    q = analysis_script("robust_queue")
    name = "ferl_varied_v2_robust_x_s0"
    assert q.running_judge(name, tmp_path) is None  # no file
    judge = subprocess.Popen([sys.executable, "-c", "import time; print('up', flush=True); "
                              "time.sleep(60)", "--judge", name], stdout=subprocess.PIPE)
    try:
        assert judge.stdout.readline() == b"up\n"  # its own command line now, not the fork's
        (tmp_path / f"judge_{name}.pid").write_text(str(judge.pid))
        assert q.running_judge(name, tmp_path) == judge.pid
        assert q.running_judge("ferl_varied_v2_robust_y_s0", tmp_path) is None
        (tmp_path / f"judge_{name}.pid").write_text(str(os.getpid()))  # not a judge
        assert q.running_judge(name, tmp_path) is None
        (tmp_path / f"judge_{name}.pid").write_text(str(judge.pid))
        assert q._alive(judge.pid)
        judge.kill()
        for _ in range(100):  # killed and not reaped yet: a zombie, which has ended
            if not q._alive(judge.pid):
                break
            time.sleep(0.05)
        assert not q._alive(judge.pid)
    finally:
        judge.kill()
        judge.wait()
    assert q.running_judge(name, tmp_path) is None  # it ended: the file is stale
    (tmp_path / f"judge_{name}.pid").write_text("not a pid")
    assert q.running_judge(name, tmp_path) is None
