"""analysis/ship_run.py: a finished run into models/policies, refusing to ship over a shipped
run unless asked (a mended retraining), and then naming what it replaced."""

import json

import pytest
from conftest import analysis_script, random_policy


@pytest.fixture()
def shipping(tmp_path, monkeypatch):
    m = analysis_script("ship_run")
    policies, resume = tmp_path / "policies", tmp_path / "resume"
    policies.mkdir()
    monkeypatch.setattr(m, "POLICIES", policies)
    monkeypatch.setattr(m, "RESUME", resume)
    monkeypatch.setattr(m, "_head", lambda: "a" * 40)
    monkeypatch.setattr(m, "FIGURES", tmp_path / "figures")
    (tmp_path / "figures").mkdir()
    return m, policies


def _run(folder, seed):
    import dataclasses

    folder.mkdir()
    pf = random_policy(seed=seed)
    dataclasses.replace(pf, meta={"timesteps": 8_007_680}).save(folder / "policy.pt")
    random_policy(seed=seed + 100).save(folder / "milestone_2.4M.pt")
    (folder / "config.yaml").write_text("case: ferl_varied\n")
    (folder / "run.json").write_text(json.dumps({"seed": seed}))
    (folder / "curves.csv").write_text("timesteps,wall_time_s\n8007680,3000\n")
    return folder


def test_a_run_ships_once_and_a_replacement_names_what_it_replaced(shipping, tmp_path):
    from ferl_drake.manifest import sha256_of

    m, policies = shipping
    m.ship(_run(tmp_path / "a", 0), "x_s0", manifest=False)
    assert sorted(p.name for p in policies.iterdir()) == [
        "x_s0.config.yaml", "x_s0.run.json", "x_s0_2.4M.pt", "x_s0_8M.pt", "x_s0_curves.csv"]
    old = {p.name: sha256_of(p) for p in policies.glob("*.pt")}
    before = {p.name: p.read_bytes() for p in policies.iterdir()}
    with pytest.raises(SystemExit, match="x_s0 is shipped already .*--replace"):
        m.ship(_run(tmp_path / "b", 1), "x_s0", manifest=False)
    assert {p.name: p.read_bytes() for p in policies.iterdir()} == before  # nothing written
    m.ship(tmp_path / "b", "x_s0", replace=True, manifest=False)
    record = json.loads((policies / "x_s0.run.json").read_text())
    assert record["seed"] == 1 and record["replaces"] == {"commit": "a" * 40, "sha256": old}
    assert sha256_of(policies / "x_s0_8M.pt") != old["x_s0_8M.pt"]


def test_an_rl_run_ships_the_milestone_its_claims_name(shipping, tmp_path):
    """rl's claims are at 3.6 M and 8 M (claims.py): its run ships NAME_3.6M.pt, the checkpoint
    at 9 × the 409,600-step checkpoint interval whatever the config's keep_every (the
    quadruped's rl config has none: before, its "3.6M" was the 2.4 M checkpoint), and refuses
    a run that lacks it; a replacement removes the 2.4 M file a run shipped wrongly before
    would have left."""
    m, policies = shipping
    run = _run(tmp_path / "a", 0)
    (run / "config.yaml").write_text("case: rl\nruntime:\n  keep_every: 2457600\n")
    assert {k: p.name for k, p in m.milestones(run).items()} == {"3.6M": "step_003686400"}
    (run / "checkpoints" / "step_003706880").mkdir(parents=True)  # past the interval's start
    assert {k: p.name for k, p in m.milestones(run).items()} == {"3.6M": "step_003706880"}
    (run / "checkpoints" / "step_003706880").rmdir()
    with pytest.raises(SystemExit, match="no 3.6M milestone .*step_003686400.*milestone_3.6M"):
        m.ship(run, "r_s0", manifest=False)
    assert not any(policies.iterdir())
    (run / "milestone_2.4M.pt").rename(run / "milestone_3.6M.pt")
    (policies / "r_s0_2.4M.pt").write_bytes(b"old")
    m.ship(run, "r_s0", replace=True, manifest=False)
    assert sorted(p.name for p in policies.glob("*.pt")) == ["r_s0_3.6M.pt", "r_s0_8M.pt"]
    assert m.milestones(_run(tmp_path / "b", 1))["2.4M"].name == "step_002457600"  # a FERL case


def test_an_unfinished_or_incomplete_run_is_refused_before_anything_is_written(shipping,
                                                                               tmp_path):
    m, policies = shipping
    run = _run(tmp_path / "a", 0)
    (run / "curves.csv").unlink()
    with pytest.raises(SystemExit, match="no curves.csv"):
        m.ship(run, "x_s0", manifest=False)
    (run / "policy.pt").unlink()
    with pytest.raises(SystemExit, match="has not finished"):
        m.ship(run, "x_s0", manifest=False)
    assert not any(policies.iterdir())


def test_a_finished_run_travels_as_its_policy_an_unfinished_one_as_a_checkpoint(shipping,
                                                                              tmp_path):
    """A finished run waiting for its seeds is carried as its policy.pt, byte for byte (the
    next session ships it); an unfinished one as its newest checkpoint."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_training import tiny

    from ferl_drake.training.train import train

    m, _ = shipping
    run = train(tiny(steps=256), tmp_path / "run", progress=False, quiet=True)
    dest = m.carry(run, "x_s0", blocks=False)
    assert (dest / "policy.pt").read_bytes() == (run / "policy.pt").read_bytes()
    assert {p.name for p in dest.iterdir()} == {"config.yaml", "run.json", "curves.csv",
                                                "policy.pt"}  # no optimizer state to resume
    (run / "policy.pt").unlink()  # unfinished: its newest checkpoint instead
    dest = m.carry(run, "x_s0", blocks=False)
    assert [p.name for p in (dest / "checkpoints").iterdir()] == ["step_000000256"]
    assert not (dest / "policy.pt").exists()


def test_analysis_results_follow_the_files(shipping, tmp_path):
    """A result measured on a run's file before shipping takes the shipped name; a replaced
    policy's results leave the caches for the archive (under the replaced file's SHA-256), so
    no table shows them as the new file's and every script recomputes the name."""
    from ferl_drake.manifest import sha256_of

    m, policies = shipping
    figures = tmp_path / "figures"
    a = _run(tmp_path / "a", 0)
    (figures / "robust.json").write_text(json.dumps({str(a / "policy.pt"): {"falls": 1},
                                                     "other_s0_8M": {"falls": 2}}))
    m.ship(a, "x_s0", manifest=False)
    assert json.loads((figures / "robust.json").read_text()) == {
        "x_s0_8M": {"falls": 1}, "other_s0_8M": {"falls": 2}}
    old = sha256_of(policies / "x_s0_8M.pt")
    (figures / "evaluation.json").write_text(json.dumps({
        "x_s0_8M|nominal": {"fall_rate": 0.1}, "x_s0_2.4M|sap": {"fall_rate": 0.2},
        "x_s0_80M|nominal": {"fall_rate": 0.3}}))
    (figures / "results").mkdir()
    (figures / "results" / "results.json").write_text(json.dumps([
        {"policy": "x_s0_8M.pt", "vx": 1.0}, {"policy": "y_s0_8M.pt", "vx": 2.0}]))
    (figures / "broken.json").write_text("{")
    b = _run(tmp_path / "b", 1)
    with pytest.raises(SystemExit, match="broken.json: not readable JSON"):
        m.ship(b, "x_s0", replace=True, manifest=False)
    assert sha256_of(policies / "x_s0_8M.pt") == old  # checked before anything was written
    (figures / "broken.json").unlink()
    m.ship(b, "x_s0", replace=True, manifest=False)
    assert json.loads((figures / "evaluation.json").read_text()) == {
        "x_s0_80M|nominal": {"fall_rate": 0.3}}  # another policy's name, not a prefix match
    assert json.loads((figures / "robust.json").read_text()) == {"other_s0_8M": {"falls": 2}}
    assert json.loads((figures / "results" / "results.json").read_text()) == [
        {"policy": "y_s0_8M.pt", "vx": 2.0}]
    archive = json.loads((figures / "replaced.json").read_text())
    assert archive["x_s0_8M"][old] == {"commit": "a" * 40, "caches": {
        "evaluation.json": {"x_s0_8M|nominal": {"fall_rate": 0.1}},
        "robust.json": {"x_s0_8M": {"falls": 1}},
        "results/results.json": {"x_s0_8M": {"policy": "x_s0_8M.pt", "vx": 1.0}}}}
    assert archive["x_s0_2.4M"][next(iter(archive["x_s0_2.4M"]))]["caches"] == {
        "evaluation.json": {"x_s0_2.4M|sap": {"fall_rate": 0.2}}}


def test_the_mend_table_keeps_a_replaced_files_row(tmp_path, monkeypatch):
    """After a mended retraining replaces a policy, its before/after-the-mend row is the old
    file's (from the archive), labelled as such; the new file has no drifting record."""
    t = analysis_script("evaluation_table")

    def ev(falls, mended):
        return {"fall_rate": falls, "fall_ci": [falls / 2, falls * 2], "steady_vx": 4.0,
                "steady_vx_ci": [3.9, 4.1], "gait_share": {"run": 1.0},
                "plant": {"unit_quaternion": mended}}

    archive = {"x_s0_8M": {"f" * 64: {"commit": "b" * 40, "caches": {
        "evaluation.json": {"x_s0_8M|nominal": ev(0.3, True)},
        "evaluation_drifting.json": {"x_s0_8M|nominal": ev(0.1, False)}}}}}
    (tmp_path / "replaced.json").write_text(json.dumps(archive))
    monkeypatch.setattr(t, "REPLACED", tmp_path / "replaced.json")
    rows = t.mend_table({"x_s0_8M|nominal": ev(0.01, True)}, {}, {"x_s0_8M": {}}).splitlines()
    assert len(rows) == 3 and rows[2].startswith("| x_s0_8M (the file replaced at bbbbbbb) "
                                                 "| 10 % (5 %–20 %) → 30 % (15 %–60 %)")


def test_a_result_follows_its_file_by_the_hash_it_records(shipping, tmp_path):
    """A run measured in an earlier session's folder (gone since; it was carried and copied
    back) is matched by the SHA-256 its result records, not by the path."""
    from ferl_drake.manifest import sha256_of

    m, _ = shipping
    a = _run(tmp_path / "a", 0)
    sha = sha256_of(a / "policy.pt")
    (tmp_path / "figures" / "robust.json").write_text(json.dumps({
        "runs/gone/policy.pt": {"falls": 3, "policy_sha256": sha},
        "runs/other/policy.pt": {"falls": 4, "policy_sha256": "0" * 64}}))
    m.ship(a, "x_s0", manifest=False)
    assert json.loads((tmp_path / "figures" / "robust.json").read_text()) == {
        "x_s0_8M": {"falls": 3, "policy_sha256": sha},
        "runs/other/policy.pt": {"falls": 4, "policy_sha256": "0" * 64}}
