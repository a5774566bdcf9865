import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import random_policy, strict_loads

from ferl_drake.gait.report import FIGURES


@pytest.fixture(scope="module")
def analyzed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("an")
    policy = tmp / "p.pt"
    random_policy(act_dim=9, case="ferl_varied").save(policy)
    out = tmp / "report"
    r = subprocess.run([sys.executable, "-m", "ferl_drake.cli", "analyze", str(policy),
                        "--out", str(out), "--seconds", "2", "--no-push"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return out, r.stdout


def test_analyze_writes_every_figure_and_the_report(analyzed):
    out, stdout = analyzed
    for name in FIGURES + ("report.html", "replay.html", "rollout.npz", "metrics.json"):
        assert (out / name).stat().st_size > 1000, name
    text = (out / "metrics.json").read_text()  # strict JSON: what it cannot measure is null
    s = strict_loads(text)
    assert "null" in text
    assert s["gait"]["gait"] == "fall"  # an untrained policy falls
    assert not s["limit_cycle"]["found"] and s["limit_cycle"]["reason"]
    assert [o["k"] for o in s["periodic_orbits"]] == [1, 2, 3, 4]
    assert not any(o["found"] for o in s["periodic_orbits"])  # it fell: no orbit, said so
    assert all(o["reason"] for o in s["periodic_orbits"])
    assert s["gait_dynamics"]["verdict"] in ("no orbit", "no sections", "chaotic")
    # 2 s and a fall: too few strides, and it says so rather than giving a number.
    assert "at least" in s["stride_stability"]["phases"]["0.00"]["error"]
    assert "at least 3" in s["humanlike"]["error"]
    report = (out / "report.html").read_text()
    for name in FIGURES:
        assert f'src="{name}"' in report
    assert "gait:" in stdout


def test_the_gait_animation_moves_and_shows_the_robot(analyzed):
    from PIL import Image

    im = Image.open(analyzed[0] / "gait.gif")
    assert im.n_frames >= 5  # a fall after ~0.5 s still gives a few frames at 12 fps
    frames = []
    for k in (0, im.n_frames - 1):
        im.seek(k)
        frames.append(np.asarray(im.convert("RGB"), dtype=int))
    blue = [(f[:, :, 2] > f[:, :, 0] + 60).mean() for f in frames]  # the torso's colour
    assert min(blue) > 0.005
    assert np.abs(frames[0] - frames[-1]).mean() > 0.5  # the legs moved between them


def chromium():
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _screenshot(url: str, shot, profile, at_ms: int, timeout: float):
    """One headless Chromium screenshot. Virtual time with Meshcat's render loop stalled 3 of
    28 starts here (and twice running in CI); with every compositor stage run before each
    draw, 0 of 36."""
    return subprocess.run([
        chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
        "--run-all-compositor-stages-before-draw", "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
        "--enable-logging=stderr", "--window-size=800,600",
        f"--virtual-time-budget={at_ms}", f"--screenshot={shot}", url],
        capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    """Headless Chromium started once on a trivial page: a first start on a fresh machine
    (font cache, profile) can be slow, and where the browser itself cannot start the
    replay tests skip, naming it; a replay page that then hangs is the page's fault."""
    tmp = tmp_path_factory.mktemp("browser")
    page = tmp / "blank.html"
    page.write_text("<html><body style='background:#3359a6'></body></html>")
    for attempt in range(2):
        try:
            _screenshot(page.as_uri(), tmp / "blank.png", tmp / f"profile{attempt}", 100, 180)
        except subprocess.TimeoutExpired:
            continue
        if (tmp / "blank.png").exists():
            return
    pytest.skip("headless Chromium does not render a blank page here within 180 s")


def screenshot_robot_pixels(html, tmp_path, at_ms: int) -> int:
    """Renders a replay in headless Chromium `at_ms` of virtual time after loading (the
    recording autoplays) and counts the torso's blue (0.20, 0.35, 0.65) pixels."""
    import matplotlib.image

    shot = tmp_path / f"shot_{html.stem}_{at_ms}.png"
    for attempt in range(3):  # should a start still stall: again, on a fresh profile
        try:
            r = _screenshot(html.as_uri(), shot,
                            tmp_path / f"profile_{html.stem}_{at_ms}_{attempt}", at_ms, 90)
            break
        except subprocess.TimeoutExpired:
            if attempt == 2:
                raise
    assert shot.exists(), r.stderr[-2000:]
    console_errors = [line for line in r.stderr.splitlines()
                      if "CONSOLE" in line and ("Error" in line or "Uncaught" in line)]
    assert not console_errors, console_errors
    img = (matplotlib.image.imread(shot)[:, :, :3] * 255).astype(int)
    blue = (np.abs(img[:, :, 0] - 51) < 40) & (np.abs(img[:, :, 1] - 89) < 45) & \
        (img[:, :, 2] > 110) & (img[:, :, 2] > img[:, :, 0] + 40)
    return int(blue.sum())


needs_chromium = pytest.mark.skipif(chromium() is None, reason="Debian's chromium is not "
                                    "installed (.ci/run installs it)")


@needs_chromium
def test_meshcat_replay_renders_the_robot_in_headless_chromium(browser, analyzed, tmp_path):
    out, _ = analyzed
    assert screenshot_robot_pixels(out / "replay.html", tmp_path, 8000) > 30, \
        "no robot pixels in the screenshot"


@needs_chromium
def test_a_replay_follows_the_robot_for_its_whole_length(browser, tmp_path):
    """The shipped runner covers ~12 m in 5 s: in view at 4.8 s with the tracking replay, out
    of view at 4.8 s without it (so the check can fail)."""
    from ferl_drake.diagram import build_diagram
    from ferl_drake.gait.record import record, replay_meshcat, write_replay
    from ferl_drake.resources import shipped_policy

    meshcat = replay_meshcat()
    fd = build_diagram("ferl_varied", feedback=shipped_policy("ferl_varied_v2_ds0_s2_8M"),
                       meshcat=meshcat)
    r = record(fd, seconds=5.0)
    assert r.base_pose[-1, 4] > 8.0
    write_replay(meshcat, tmp_path / "fixed.html")  # one recording, written as it is, then
    write_replay(meshcat, tmp_path / "follow.html", follow=r)  # with the tracking shot
    follow, fixed = tmp_path / "follow.html", tmp_path / "fixed.html"
    assert screenshot_robot_pixels(follow, tmp_path, 4800) > 30
    assert screenshot_robot_pixels(fixed, tmp_path, 4800) < 5


def test_reward_curves_plot_reads_csv_files_and_leaves_them_alone(tmp_path):
    from ferl_drake.gait.report import plot_reward_curves

    csv_path = tmp_path / "a_curves.csv"
    text = "timesteps,ep_rew_mean\n20480,90.0\n40960,120.0\n"
    csv_path.write_text(text)
    run = tmp_path / "run"
    run.mkdir()
    (run / "curves.csv").write_text(text)
    plot_reward_curves({"a": csv_path, "b": run}, tmp_path / "fig.png")
    assert csv_path.read_text() == text and (run / "curves.csv").read_text() == text
    assert (tmp_path / "fig.png").read_bytes()[:4] == b"\x89PNG"


def test_case_velocity_panels_one_per_case(analyzed, tmp_path):
    import matplotlib.image

    from ferl_drake.gait.record import Rollout
    from ferl_drake.gait.report import plot_case_velocities

    r = Rollout.load(analyzed[0] / "rollout.npz")
    plot_case_velocities({"a": {"2.4M": (r, 1.7), "8M": (r, None)}}, tmp_path / "one.png")
    plot_case_velocities({"a": {"2.4M": (r, 1.7)}, "b": {"8M": (r, 3.0)}}, tmp_path / "two.png")
    one, two = (matplotlib.image.imread(tmp_path / f) for f in ("one.png", "two.png"))
    assert two.shape[1] == 2 * one.shape[1] and two.shape[0] == one.shape[0]  # a panel a case
    with pytest.raises(ValueError, match="at least one case"):
        plot_case_velocities({}, tmp_path / "none.png")
