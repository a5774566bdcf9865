"""The package installed from its wheel, away from the checkout, finds its model and policies."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    # Built from the tree's files alone (tracked and new, not ignored), as a clean clone would:
    # setuptools' build/ scratch folder of the checkout may hold stale files.
    import shutil

    src = tmp / "src"
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split("\n")
    for name in filter(None, files):
        if (ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                        "--no-build-isolation", str(src), "-w", str(tmp / "dist")],
                       capture_output=True, text=True, cwd=tmp)
    if r.returncode != 0:
        pytest.fail(f"wheel build failed: {r.stderr[-2000:]}")
    (wheel,) = (tmp / "dist").glob("ferl_drake-*.whl")
    site = tmp / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                        str(site), str(wheel)], capture_output=True, text=True, cwd=tmp)
    assert r.returncode == 0, r.stderr[-2000:]
    return site


def _modules() -> list[str]:
    pkg = ROOT / "ferl_drake"
    return sorted(".".join(p.relative_to(ROOT).with_suffix("").parts).replace(".__init__", "")
                  for p in pkg.rglob("*.py"))


def test_the_installed_wheel_runs_a_shipped_policy_from_any_folder(installed, tmp_path):
    """The wheel holds the demo's policy only; another manifest policy is fetched by name from
    a loopback HTTP server into the user cache, hash-checked; the configs ship too."""
    import functools
    import http.server
    import threading

    wheel = next((installed.parent / "dist").glob("ferl_drake-*.whl"))
    assert wheel.stat().st_size <= 10 * 2**20, wheel.stat().st_size
    handler = functools.partial(http.server.SimpleHTTPRequestHandler,
                                directory=str(ROOT / "models" / "policies"))
    handler.log_message = lambda *a: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    code = """
import gymnasium as gym
import ferl_drake
from ferl_drake.diagram import build_diagram
from ferl_drake.resources import case_config, configs_dir, data_dir
assert ferl_drake.__file__.startswith(SITE), ferl_drake.__file__
assert str(data_dir()).startswith(SITE) and str(configs_dir()).startswith(SITE)
assert sorted(p.name for p in (data_dir() / "policies").glob("*.pt")) == [
    "ferl_varied_v2_ds0_s0_8M.pt"]
env = gym.make(ferl_drake.ENV_ID, policy="ferl_varied_v2_ds0_s0_8M")
obs, _ = env.reset(seed=0)
for _ in range(50):
    obs, r, term, trunc, _ = env.step(env.unwrapped.policy_action(obs))
assert not term
fd = build_diagram(feedback="ferl_fixed_v2_s0_8M")  # fetched from FERL_POLICY_SOURCE
import importlib, pkgutil
for m in MODULES:  # every module of the checkout is in the wheel and imports
    importlib.import_module(m)
from ferl_drake.resources import robot_spec
spec_env = gym.make(ferl_drake.ROBOT_ENV_ID, spec=robot_spec("quadruped"))
spec_env.reset(seed=0)
print("ok", fd.case.name, case_config("ferl_varied").name)
""".replace("SITE", repr(str(installed))).replace("MODULES", repr(_modules()))
    env = dict(os.environ, PYTHONPATH=str(installed), FERL_DRAKE_CACHE=str(tmp_path / "cache"),
               FERL_POLICY_SOURCE=f"http://127.0.0.1:{server.server_address[1]}")
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           cwd=tmp_path, env=env, timeout=300)
    finally:
        server.shutdown()
    assert r.returncode == 0, r.stderr[-3000:]
    assert "ok ferl_fixed ferl_varied.yaml" in r.stdout
    assert list((tmp_path / "cache").rglob("ferl_fixed_v2_s0_8M.pt"))


def test_doc_blocks_replace_only_between_their_markers(tmp_path):
    from ferl_drake.figures import write_doc_blocks

    doc = tmp_path / "d.md"
    write_doc_blocks(doc, {"a": "one"}, title="# T\n")
    assert doc.read_text() == "# T\n\n<!-- a:begin -->\none\n<!-- a:end -->\n"
    doc.write_text(doc.read_text().replace("# T", "# T\n\nprose") + "\nafter\n")
    write_doc_blocks(doc, {"a": "two", "b": "new"})
    text = doc.read_text()
    assert "prose" in text and "after" in text and "one" not in text
    assert text.index("<!-- a:begin -->\ntwo\n<!-- a:end -->") < text.index("after")
    assert text.rstrip().endswith("<!-- b:begin -->\nnew\n<!-- b:end -->")


def test_a_doc_is_read_and_written_under_its_lock(tmp_path):
    """While another process holds the doc's lock, a writer neither reads nor writes; it
    writes once the lock is free, keeping the block written meanwhile (two scripts writing
    blocks of one doc at once lose neither)."""
    import fcntl
    import subprocess
    import sys
    import time

    doc = tmp_path / "d.md"
    doc.write_text("# T\n\n<!-- a:begin -->\n<!-- a:end -->\n")
    code = ("import sys; from ferl_drake.figures import write_doc_blocks; "
            "write_doc_blocks(sys.argv[1], {'b': 'from b'})")
    with open(tmp_path / ".d.md.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        writer = subprocess.Popen([sys.executable, "-c", code, str(doc)])  # fds not inherited
        time.sleep(3.0)  # its imports done, it waits on the lock
        assert writer.poll() is None and "from b" not in doc.read_text()
        doc.write_text(doc.read_text().replace("<!-- a:begin -->\n", "<!-- a:begin -->\nmine\n"))
    assert writer.wait(60) == 0
    text = doc.read_text()
    assert "<!-- a:begin -->\nmine\n" in text and "<!-- b:begin -->\nfrom b\n" in text


def test_analysis_caches_keep_shipped_policies_and_say_what_to_run(tmp_path):
    import json

    from ferl_drake.figures import cached_results

    cache = tmp_path / "c.json"
    assert cached_results(cache, ["a", "b"]) == ({}, ["a", "b"])  # no cache yet: run all
    cache.write_text(json.dumps({"a": {"n": 50}, "b": {"n": 10}, "gone": {"n": 50}}))
    results, todo = cached_results(cache, ["a", "b", "c"])
    assert sorted(results) == ["a", "b"] and todo == ["c"]  # a removed policy drops out
    results, todo = cached_results(cache, ["a", "b", "c"], valid=lambda r: r["n"] == 50)
    assert sorted(results) == ["a"] and todo == ["b", "c"]  # a stale entry is re-run
    assert cached_results(cache, ["a", "b", "c"], only="[ab]")[1] == ["a", "b"]
    assert cached_results(cache, ["a", "b", "c"], wanted=["b"])[1] == []


def test_a_per_policy_script_measures_what_its_cache_lacks_and_writes_its_block(tmp_path):
    import json

    from ferl_drake.figures import measure_block

    cache, doc, measured = tmp_path / "c.json", tmp_path / "d.md", []
    cache.write_text(json.dumps({"a": {"n": 1}, "gone": {"n": 9}}))
    doc.write_text("intro\n<!-- k:begin -->\nold\n<!-- k:end -->\nafter\n")

    def measure(name):
        measured.append(name)
        return {"n": len(name)}

    def table(results):
        return ", ".join(f"{k}={v['n']}" for k, v in results.items())

    assert measure_block(cache, ["b", "a"], measure, table, doc, "k") == "b=1, a=1"
    assert measured == ["b"]  # a was cached; the names' order, not the cache's
    assert doc.read_text() == "intro\n<!-- k:begin -->\nb=1, a=1\n<!-- k:end -->\nafter\n"
    measure_block(cache, ["b", "a"], measure, table, doc, "k", only="a")
    assert measured == ["b", "a"] and "gone" in json.loads(cache.read_text())


def test_checkout_scripts_load_as_modules_and_only_from_the_checkout():
    from ferl_drake.resources import checkout_script

    gen = checkout_script("models/generate_ranger_max.py")
    assert sys.modules["generate_ranger_max"] is gen and callable(gen.variant)
    for bad in ("/etc/passwd", "../outside.py", "analysis/no_such_script.py"):
        with pytest.raises(FileNotFoundError, match="no checkout script"):
            checkout_script(bad)
