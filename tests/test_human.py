"""Humanlike markers on synthetic strides with known answers; the reference file."""

import numpy as np
import pytest

from ferl_drake.gait.human import (
    CURVE_JOINTS,
    human_curve,
    humanlike_markers,
    judge,
    load_references,
    paper_statements,
    references_digest,
)
from ferl_drake.gait.record import Rollout


def synthetic_walk(strides=8, T=1.0, dt=0.01, speed=1.2):
    """Left stance the first 60 % of each stride, right stance shifted by half a stride: duty
    0.6, double support 0.2; left knee 20° in stance, 60° in swing; left ankle 0 in stance,
    15° plantarflexed at toe-off; the torso at `speed`."""
    n = int(strides * T / dt)
    t = np.arange(n) * dt
    phase = (t % T) / T
    left = phase < 0.6
    right = ((phase + 0.5) % 1.0) < 0.6
    q = np.zeros((n, 8))
    q[:, 2] = np.radians(np.where(left, 20.0, 60.0))
    q[:, 3] = np.radians(np.where(left, 0.0, -15.0))  # plantarflexion is negative ankle
    q[:, 1] = np.radians(20 * np.sin(2 * np.pi * phase))  # hip: 40° range
    pose = np.zeros((n, 7))
    pose[:, 0] = 1.0
    pose[:, 4] = speed * t
    vel = np.zeros((n, 6))
    vel[:, 3] = speed
    return Rollout(t=t, base_pose=pose, base_velocity=vel, joint_angles=q,
                   joint_velocities=np.zeros((n, 8)), k_p=np.zeros(n), t_p=np.zeros(n),
                   t_step=np.zeros(n), contact=np.column_stack([left, right]),
                   contact_force=np.zeros((n, 2)), foot_position=np.zeros((n, 2, 3)),
                   dt=dt, leg_length=0.96)


def test_markers_of_synthetic_strides_are_the_known_answers():
    m = humanlike_markers(synthetic_walk(), skip=0.5)
    assert m["strides"] >= 5
    assert m["duty_factor"][0] == pytest.approx(0.6, abs=0.02)
    assert m["double_support"][0] == pytest.approx(0.2, abs=0.02)
    assert m["flight"][0] == pytest.approx(0.0, abs=1e-9)
    assert m["stance_knee_flexion_deg"][0] == pytest.approx(20.0, abs=0.5)
    assert m["knee_rom_deg"][0] == pytest.approx(40.0, abs=0.5)
    assert m["hip_rom_deg"][0] == pytest.approx(40.0, abs=1.0)
    assert m["pushoff_plantarflexion_deg"][0] == pytest.approx(15.0, abs=0.5)
    assert m["stride_frequency_hz"][0] == pytest.approx(1.0, abs=0.02)
    assert m["stride_length_per_leg"][0] == pytest.approx(1.2 / 0.96, abs=0.02)
    assert m["froude"][0] == pytest.approx(1.2 ** 2 / (9.81 * 0.96), rel=1e-6)
    assert m["step_time_symmetry"][0] == pytest.approx(0.0, abs=0.03)
    assert m["stride_time_cv"][0] == pytest.approx(0.0, abs=0.02)
    s = paper_statements(m)
    assert s["straight_stance_leg"]["holds"] and s["push_off"]["holds"]
    rows = {r["marker"]: r for r in judge(m, "walk")}
    assert rows["duty_factor"]["inside"] and rows["stance_knee_flexion_deg"]["inside"]
    assert not rows["knee_rom_deg"]["inside"]  # 40° is below a human's 55–70°
    # synthetic feet never move: no step lengths, so "not measured", neither in nor out
    assert np.isnan(m["step_length_symmetry"][0])
    assert rows["step_length_symmetry"]["inside"] is None


def test_the_reference_file_loads_and_names_its_sources(tmp_path):
    refs = load_references()
    assert {"walk", "run", "sources"} <= set(refs)
    for gait in ("walk", "run"):
        for entry in refs[gait].values():
            assert entry["source"] in refs["sources"]
    assert refs["walk"]["froude"]["range"][1] == pytest.approx(0.5)  # the walk-run transition
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "other"}')
    with pytest.raises(ValueError, match="not a ferl_drake.human_gait_references.v1"):
        load_references(bad)


def test_the_references_digest_tells_a_table_judged_against_other_ranges():
    """humanlike.py re-runs a cached table whose digest differs: one judged before a marker
    was added (fewer markers) or against another range; the sources' text and key order do
    not matter."""
    import copy

    refs = load_references()
    same = copy.deepcopy(refs)
    same["sources"] = {}  # the citations' text is not what a table is judged against
    same["walk"] = dict(reversed(list(same["walk"].items())))
    assert references_digest(same) == references_digest(refs) == references_digest()
    fewer = copy.deepcopy(refs)
    fewer["run"].pop("stride_time_cv")
    wider = copy.deepcopy(refs)
    wider["walk"]["froude"]["range"] = [0.0, 0.6]
    assert len({references_digest(r) for r in (refs, fewer, wider)}) == 3


def test_human_curves_pass_through_their_key_points_and_close(tmp_path):
    import json

    refs = load_references()
    for gait in ("walk", "run"):
        for joint in CURVE_JOINTS:
            pts = refs["curves"][gait][joint]
            pct = np.array([p[0] for p in pts], float)
            angle, band = human_curve(gait, joint, pct, refs)
            np.testing.assert_allclose(angle, [p[1] for p in pts], atol=1e-9)
            assert band > 0
            a0, _ = human_curve(gait, joint, np.array([0.0, 100.0]), refs)
            assert a0[0] == pytest.approx(a0[1])  # periodic
    # The walking knee's swing peak (~60° near 73 %) is its maximum over the cycle.
    knee, _ = human_curve("walk", "knee_flexion_deg", np.linspace(0, 100, 201), refs)
    assert 55 < knee.max() < 70 and 65 < np.linspace(0, 100, 201)[knee.argmax()] < 80
    assert human_curve("walk", "elbow_deg", [10.0], refs) is None
    broken = dict(refs, curves={"walk": {"source": "perry2010", "band_deg": 8,
                                         "knee_flexion_deg": [[0, 5], [50, 20], [40, 5]]}})
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(broken))
    with pytest.raises(ValueError, match="from 0 to 100 % of the cycle in increasing order"):
        load_references(bad)
    assert refs["walk"]["step_time_symmetry"]["source"] == "patterson2010"


def test_too_few_strides_are_said_not_guessed():
    m = humanlike_markers(synthetic_walk(strides=3), skip=0.5)
    assert "at least 3" in m["error"]


def test_markers_of_a_shipped_gait_are_finite_and_in_range():
    m = humanlike_markers(Rollout.load("docs/figures/results/ferl_varied_2.4M/rollout.npz"))
    for name in ("step_length_symmetry", "step_time_symmetry"):
        assert 0 <= m[name][0] <= 2
    assert 0 < m["pushoff_impulse"][0] < 2 and 0 < m["swing_clearance_per_leg"][0] < 0.5


def test_step_length_symmetry_needs_two_forward_steps():
    from types import SimpleNamespace

    from ferl_drake.gait.human import _step_length_symmetry

    def stride(left_land, right_land, left_next):
        x = np.zeros((11, 2, 3))
        x[:, 0, 0], x[:, 1, 0] = left_land, right_land
        x[10, 0, 0] = left_next
        return SimpleNamespace(foot_position=x)

    right_td = np.array([4])  # the right foot lands at sample 5 of the stride 0..10
    assert _step_length_symmetry(stride(0.0, 0.5, 1.0), 0, 10, right_td) == pytest.approx(0.0)
    # steps 0.6 and 0.2: 2·0.4/0.8
    assert _step_length_symmetry(stride(0.0, 0.6, 0.8), 0, 10, right_td) == pytest.approx(1.0)
    # the right foot lands behind the left (a skip): no index, not 2|L−R|/(L+R) = 402
    assert np.isnan(_step_length_symmetry(stride(0.0, -0.1, 0.001), 0, 10, right_td))
    assert np.isnan(_step_length_symmetry(stride(0.0, 0.5, 1.0), 0, 10, np.array([], int)))
