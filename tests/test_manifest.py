"""The policy manifest: names, hashes, and fetching from a folder or an HTTP server."""

import functools
import http.server
import json
import threading
from pathlib import Path

import pytest

from ferl_drake import manifest as mf
from ferl_drake.control.policy import PolicyFile


@pytest.fixture
def served(tmp_path, monkeypatch):
    """A manifest of two small policies, a folder and a loopback HTTP server serving them, an
    empty cache, and no checkout copy."""
    from conftest import random_policy

    src = tmp_path / "src"
    src.mkdir()
    entries = {}
    for i, name in enumerate(["demo_a_8M", "demo_b_8M"]):
        path = src / f"{name}.pt"
        random_policy(seed=i).save(path)
        entries[name] = mf.Entry(name=name, case="ferl_varied", model="ranger_max_v2",
                                 setting="paper", seed=i, milestone="8M", steps=8_000_000,
                                 sha256=mf.sha256_of(path), size=path.stat().st_size,
                                 status="current")
    index = tmp_path / "index.json"
    mf.write_manifest(entries, index)
    manifest = mf.load_manifest(index)
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(src))
    handler.log_message = lambda *a: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    monkeypatch.setenv("FERL_DRAKE_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("FERL_POLICY_SOURCE", raising=False)
    monkeypatch.setattr(mf, "data_dir", lambda: tmp_path / "no_checkout")
    yield manifest, src, f"http://127.0.0.1:{server.server_address[1]}", tmp_path
    server.shutdown()


def test_a_policy_is_fetched_from_a_loopback_server_into_the_cache(served):
    manifest, src, url, tmp = served
    with pytest.raises(mf.ManifestError, match="not in this installation"):
        mf.fetch("demo_a_8M", manifest=manifest)
    path = mf.fetch("demo_a_8M", source=url, manifest=manifest)
    assert path.is_file() and str(path).startswith(str(tmp / "cache"))
    assert path.read_bytes() == (src / "demo_a_8M.pt").read_bytes()
    PolicyFile.load(path)
    # A second fetch is the cache's copy, no source needed; a folder is a source too.
    assert mf.fetch("demo_a_8M", manifest=manifest) == path
    assert mf.fetch("demo_b_8M", source=str(src), manifest=manifest).is_file()


def test_gym_make_fetches_a_manifest_policy_by_name(served, monkeypatch):
    import gymnasium as gym

    import ferl_drake

    manifest, src, url, tmp = served
    monkeypatch.setenv("FERL_POLICY_SOURCE", url)
    monkeypatch.setattr(mf, "load_manifest", lambda path=None: manifest)
    env = gym.make(ferl_drake.ENV_ID, policy="demo_b_8M", disable_env_checker=True).unwrapped
    obs, _ = env.reset(seed=0)
    assert env.policy_action(obs).shape == (9,)


def test_a_bad_download_leaves_nothing_in_the_cache(served):
    manifest, src, url, tmp = served
    cache = tmp / "cache"
    (src / "demo_a_8M.pt").write_bytes((src / "demo_a_8M.pt").read_bytes()[:1000])  # cut off
    with pytest.raises(mf.ManifestError, match="cut off"):
        mf.fetch("demo_a_8M", source=url, manifest=manifest)
    (src / "demo_b_8M.pt").write_bytes(b"x" * manifest["demo_b_8M"].size)  # same size, wrong
    with pytest.raises(mf.ManifestError, match="SHA-256 does not match"):
        mf.fetch("demo_b_8M", source=url, manifest=manifest)
    with pytest.raises(mf.ManifestError, match="download failed"):
        mf.fetch("demo_b_8M", source="http://127.0.0.1:9/", manifest=manifest)
    with pytest.raises(mf.ManifestError, match="no policy 'nope'"):
        mf.fetch("nope", source=url, manifest=manifest)
    leftovers = [p for p in cache.rglob("*") if p.is_file()] if cache.exists() else []
    assert leftovers == []


def test_malformed_manifests_are_one_line_errors(tmp_path):
    bad = tmp_path / "index.json"
    for text, match in [("[]", "is not a"), ("{", "not JSON"),
                        (json.dumps({"format": mf.MANIFEST_FORMAT, "policies": {
                            "a": {"sha256": "x"}}}), "entries take|missing"),
                        (json.dumps({"format": mf.MANIFEST_FORMAT, "policies": {"../x": {}}}),
                         "a name is")]:
        bad.write_text(text)
        with pytest.raises(mf.ManifestError, match=match) as e:
            mf.load_manifest(bad)
        assert "\n" not in str(e.value)


def test_the_shipped_manifest_matches_the_tree():
    """Every current entry's file is in the tree with its size and hash; every file in the
    tree is a current entry; superseded ones name a commit."""
    manifest = mf.load_manifest()
    folder = mf.manifest_path().parent
    files = {p.stem for p in folder.glob("*.pt")}
    assert files == {n for n, e in manifest.items() if e.status == "current"}
    for e in manifest.values():
        if e.status == "current":
            assert mf.fetch(e.name, manifest=manifest) == folder / e.file
        else:
            assert e.commit and not (folder / e.file).exists()


def test_settings_and_judged_groups_live_in_the_manifest_and_survive_a_rewrite(tmp_path):
    import json

    from ferl_drake.manifest import (
        ManifestError,
        load_groups,
        load_manifest,
        manifest_path,
        write_manifest,
    )
    from ferl_drake.resources import POLICY_SETTINGS, SHIPPED_GROUPS

    settings, judged = load_groups()
    assert (settings, judged) == (POLICY_SETTINGS, SHIPPED_GROUPS)
    assert set(judged) == {"rl", "ferl_fixed", "ferl_varied"}
    copy = tmp_path / "index.json"
    copy.write_text(manifest_path().read_text())
    write_manifest(load_manifest(copy), copy)  # entries rewritten, the tables kept
    assert load_groups(copy) == (settings, judged)
    data = json.loads(copy.read_text())
    data["settings"] = {"DS 0": {}}
    copy.write_text(json.dumps(data))
    with pytest.raises(ManifestError, match="settings must map"):
        load_groups(copy)


def _paper_config(case, robot=None):
    """A case's shipped config with the paper's feedforward: what a setting changes; a spec
    robot's: its shipped config (configs/<robot>_<case>.yaml)."""
    import dataclasses

    from ferl_drake.resources import case_config
    from ferl_drake.training.config import FeedforwardSettings, load_config

    if robot:
        return load_config(Path(__file__).parents[1] / "configs" / f"{robot}_{case}.yaml")
    return dataclasses.replace(load_config(case_config(case)), feedforward=FeedforwardSettings())


def test_every_shipped_run_was_trained_as_its_setting_says():
    """The manifest's settings table is the runs' truth: each shipped run's config is its
    case's paper config plus its setting's changes (seed and the legacy model name aside)."""
    from ferl_drake.manifest import current, load_groups
    from ferl_drake.resources import parse_policy_name
    from ferl_drake.training.config import load_config

    settings, _ = load_groups()
    runs = {e.name.rsplit("_", 1)[0]: e for e in current()}
    assert runs
    for run, e in runs.items():
        c = load_config(Path(__file__).parents[1] / "models" / "policies" / f"{run}.config.yaml")
        c = c.replace(seed=0, **{"env.model": {"ranger_max": "ranger_max_v2"}.get(
            c.env.model, c.env.model)})
        want = _paper_config(e.case, parse_policy_name(e.name)["robot"])
        if e.setting != "paper":
            want = want.replace(**settings[e.setting])
        assert c == want, f"{run} was not trained as its setting {e.setting!r} says"


def test_every_current_policy_was_trained_in_the_unit_quaternion_physics():
    """The README's promise: the drifting quaternion (drake issue 14800) is history, each
    policy trained in it superseded; a file exported before the mend records no plant."""
    from ferl_drake.manifest import current

    entries = current()
    assert entries
    drifting = [e.name for e in entries
                if not PolicyFile.load(mf.fetch(e.name)).trained_mended]
    assert not drifting, f"trained in the drifting physics: {drifting}"


@pytest.mark.parametrize("case, name, setting", [
    ("ferl_varied", "pushes", "robust_pushes"), ("ferl_varied", "long", "robust_long"),
    ("ferl_varied", "starts", "robust_starts"), ("ferl_varied", "ramp", "robust_ramp"),
    ("ferl_varied", "horizon", "robust_horizon"), ("ferl_varied", "mirror", "robust_mirror"),
    ("ferl_varied", "step", "robust_step"), ("ferl_fixed", "long", "robust_fixed_long"),
    ("ferl_fixed", "horizon", "robust_fixed_horizon"), ("ferl_fixed", "step", "robust_fixed_step"),
    ("ferl_varied", "plants", "robust_plants"), ("ferl_fixed", "plants", "robust_fixed_plants"),
    ("ferl_varied", "ramp_plants", "robust_ramp_plants"),
    ("ferl_fixed", "starts", "robust_fixed_starts"), ("ferl_varied", "lifts", "robust_lifts"),
    ("ferl_varied", "frictions", "robust_frictions"),
    ("ferl_fixed", "frictions", "robust_fixed_frictions"),
    ("ferl_varied", "capped", "robust_capped"), ("ferl_fixed", "capped", "robust_fixed_capped"),
    ("ferl_varied", "ramp_capped", "robust_ramp_capped"),
    ("ferl_fixed", "starts_frictions", "robust_fixed_starts_frictions"),
    ("ferl_varied", "noise", "robust_noise"), ("ferl_fixed", "noise", "robust_fixed_noise"),
    ("ferl_varied", "mlagents", "robust_mlagents"),
    ("ferl_fixed", "mlagents", "robust_fixed_mlagents"),
    ("ferl_varied", "mlagents_adam", "robust_mlagents_adam"),
    ("ferl_fixed", "mlagents_adam", "robust_fixed_mlagents_adam")])
def test_each_robust_config_is_its_manifest_setting(case, name, setting):
    from ferl_drake.manifest import load_groups
    from ferl_drake.training.config import load_config

    settings, _ = load_groups()
    config = load_config(Path(__file__).parents[1] / "configs" / f"{case}_robust_{name}.yaml")
    assert config == _paper_config(case).replace(**settings[setting])


def test_an_entry_names_its_robot_from_its_name():
    """current(robot=None) is Ranger Max's policies (the paper's scripts use it)."""
    import dataclasses

    from ferl_drake.manifest import current

    ranger = current()[0]
    quad = dataclasses.replace(ranger, name="quadruped_rl_s1_8M")
    assert ranger.robot is None and quad.robot == "quadruped"
    manifest = {e.name: e for e in (ranger, quad)}
    assert current(manifest, robot=None) == [ranger]
    assert current(manifest, robot="quadruped") == [quad]
