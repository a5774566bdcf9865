import numpy as np
import pytest

from ferl_drake.gait.metrics import (
    gait_metrics,
    loaded_contact,
    motion_phase,
    rollout_metrics,
    stance_bounces,
    swing_scuffs,
)

DT = 0.01


def sequence(period, left_on, right_on, right_shift, seconds=6.0, jitter_right=None):
    """Contact pattern: each foot down for a fraction of `period`; the right shifted."""
    t = np.arange(0, seconds, DT)
    phase_l = (t % period) / period
    phase_r = ((t - right_shift * period) % period) / period
    return np.stack([phase_l < left_on, phase_r < right_on], axis=1)


def test_walk_alternates_with_double_support():
    c = sequence(1.0, 0.62, 0.62, 0.5)
    m = gait_metrics(c, DT, vx=np.full(len(c), 1.2))
    assert m.gait == "walk", m.reason
    assert m.duty_factor == pytest.approx((0.62, 0.62), abs=0.01)
    assert m.double_support == pytest.approx(0.24, abs=0.02)
    assert m.flight == 0.0
    assert m.phase_offset == pytest.approx(0.5, abs=0.02)
    assert m.alternation == 1.0
    assert m.stride_time == pytest.approx(1.0, abs=0.02)
    assert m.cadence == pytest.approx(120, abs=12)
    assert m.stance_time[0] == pytest.approx(0.62, abs=0.011)
    assert m.swing_time[0] == pytest.approx(0.38, abs=0.011)
    assert m.froude == pytest.approx(1.2 ** 2 / (9.81 * 0.96))


def test_run_alternates_with_flight():
    c = sequence(0.7, 0.35, 0.35, 0.5)
    m = gait_metrics(c, DT, vx=np.full(len(c), 3.5))
    assert m.gait == "run", m.reason
    assert m.flight == pytest.approx(0.3, abs=0.03)
    assert m.double_support == 0.0


def test_skip_is_asymmetric_alternation():
    c = sequence(0.8, 0.4, 0.4, 0.3)
    m = gait_metrics(c, DT, vx=np.full(len(c), 2.5))
    assert m.gait == "skip", m.reason
    assert m.phase_offset == pytest.approx(0.3, abs=0.02)


def test_hop_moves_the_feet_together():
    together = sequence(0.5, 0.4, 0.4, 0.0)
    m = gait_metrics(together, DT, vx=np.full(len(together), 3.0))
    assert m.gait == "hop", m.reason
    lead = sequence(0.5, 0.4, 0.4, 0.08)  # the left foot always just ahead
    assert gait_metrics(lead, DT, vx=np.full(len(lead), 3.0)).gait == "hop"


def test_stand_and_fall():
    both = np.ones((300, 2), bool)
    assert gait_metrics(both, DT, vx=np.zeros(300)).gait == "stand"
    m = gait_metrics(sequence(1.0, 0.6, 0.6, 0.5), DT, vx=np.ones(600), fell=True)
    assert m.gait == "fall"


def test_step_length_from_foot_positions():
    c = sequence(1.0, 0.6, 0.6, 0.5)
    t = np.arange(len(c)) * DT
    foot_x = np.stack([t * 1.0, t * 1.0], axis=1)  # both feet advance 1 m/s on average
    m = gait_metrics(c, DT, vx=np.ones(len(c)), foot_x=foot_x)
    assert m.step_length == pytest.approx(0.5, abs=0.02)


def test_bad_shape_is_rejected():
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        gait_metrics(np.ones((10, 3)), DT)


def test_hung_feedforward_alternates():
    """Hung in the air the feet never touch; the feedforward's own lift pattern (a foot counts
    as 'down' when its ankle is near its lowest) alternates symmetrically."""
    from ferl_drake.demo import feedforward_only_run

    z = feedforward_only_run(hang=True, seconds=4.0).foot_position[:, :, 2]
    down = z - z.min(axis=0) < 0.01
    m = gait_metrics(down[100:], DT, vx=np.ones(len(down) - 100))
    assert m.alternation == 1.0
    assert m.phase_offset == pytest.approx(0.5, abs=0.05)
    assert m.gait == "walk", m.reason


def test_feedforward_alone_on_the_ground_is_a_fall():
    from ferl_drake.diagram import hold_still_feedback
    from ferl_drake.gait.record import record

    r = record(case="ferl_fixed", feedback=hold_still_feedback(), seconds=2.5)
    assert r.fell and 1.0 < r.fell_at < 2.5
    assert rollout_metrics(r).gait == "fall"


def feet_motion(period, shift, seconds=6.0, speed=1.5, amplitude=0.3):
    """Foot fore-aft positions swinging ±amplitude about a body moving at `speed`."""
    t = np.arange(0, seconds, DT)
    body = speed * t
    left = body + amplitude * np.sin(2 * np.pi * t / period)
    right = body + amplitude * np.sin(2 * np.pi * (t / period - shift))
    return np.stack([left, right], axis=1), body


def test_stance_foot_bounces_do_not_hide_the_alternation():
    """Alternating swings with a short mid-stance bounce of each foot (step-hop, step-hop):
    the touchdowns alone look in phase; the feet's swing says they alternate."""
    c = sequence(1.0, 0.55, 0.55, 0.5)
    t = np.arange(len(c)) * DT
    for foot, shift in ((0, 0.0), (1, 0.5)):
        bounce = ((t - shift) % 1.0 > 0.2) & ((t - shift) % 1.0 < 0.28)
        c[bounce, foot] = False
    foot_x, body_x = feet_motion(1.0, 0.5)
    vx = np.full(len(c), 1.5)
    from_touchdowns = gait_metrics(c, DT, vx=vx, foot_x=foot_x)
    m = gait_metrics(c, DT, vx=vx, foot_x=foot_x, body_x=body_x)
    assert m.phase_offset == pytest.approx(0.5, abs=0.02)
    assert m.alternation < 0.75  # each foot lands twice before the other does
    assert m.stride_time == pytest.approx(1.0, rel=0.05)
    assert m.touchdowns_per_stride == pytest.approx(2.0, rel=0.1)
    assert m.gait == "skip", m.reason
    # touchdowns alone misjudge the timing: the bounce is taken for the other foot's step
    assert abs(from_touchdowns.phase_offset - 0.5) > 0.1


@pytest.mark.parametrize("shift,gait", [(0.0, "hop"), (0.5, "run"), (0.3, "skip")])
def test_phase_offset_from_the_feet_swing(shift, gait):
    c = sequence(0.7, 0.35, 0.35, shift)
    foot_x, body_x = feet_motion(0.7, shift)
    m = gait_metrics(c, DT, vx=np.full(len(c), 3.0), foot_x=foot_x, body_x=body_x)
    assert m.phase_offset == pytest.approx(shift, abs=0.02) or \
        m.phase_offset == pytest.approx(1.0, abs=0.02)  # shift 0 wraps to ~1
    assert m.gait == gait, m.reason


def test_contact_chatter_is_not_a_step():
    c = sequence(1.0, 0.62, 0.62, 0.5)
    clean = gait_metrics(c, DT, vx=np.full(len(c), 1.2))
    chatter = c.copy()
    chatter[130:132, 0] = chatter[255:256, 1] = False  # 20 and 10 ms blips mid-stance
    m = gait_metrics(chatter, DT, vx=np.full(len(c), 1.2))
    assert (m.gait, m.alternation, m.touchdown_rate) == (clean.gait, 1.0, clean.touchdown_rate)
    bounce = c.copy()
    bounce[130:135, 0] = False  # 50 ms in the air: a real bounce, counted
    assert gait_metrics(bounce, DT).touchdown_rate[0] > clean.touchdown_rate[0]


def test_stance_bounces_counts_relandings_within_a_stance():
    # Left foot: lifted 0.0-0.2 s each 0.5 s stride, lands at 0.2 s, bounces 0.30-0.35 s
    # (a 50 ms hop, above the 20 ms chatter gap) and 0.40-0.41 s (chatter: not a bounce).
    t = np.arange(0, 2.0, DT)
    phase = t % 0.5
    lifting = np.stack([phase < 0.2, (phase >= 0.25) & (phase < 0.45)], axis=1)
    left = ~lifting[:, 0] & ~((phase >= 0.30 - 1e-9) & (phase < 0.35 - 1e-9)) \
        & ~((phase >= 0.40 - 1e-9) & (phase < 0.41 - 1e-9))
    right = ~lifting[:, 1]
    bounces, stances = stance_bounces(np.stack([left, right], axis=1), lifting, DT)
    left_bounces = [b for b in bounces if b[0] == 0]
    assert stances == 4 + 4  # one landing per stride per foot (the right starts down)
    assert len(left_bounces) == 4 and not [b for b in bounces if b[0] == 1]
    for foot, off, on in left_bounces:
        assert (on - off) * DT == pytest.approx(0.05, abs=1e-9)
        assert phase[on] == pytest.approx(0.35, abs=1e-9)
    # A record that starts in the air: the first landing, before any lift, is a stance.
    airborne = np.stack([left, right], axis=1)
    airborne[:5] = False
    b2, s2 = stance_bounces(airborne, lifting, DT)
    assert s2 == stances + 1 and len(b2) == len(bounces)  # the right foot's extra landing
    with pytest.raises(ValueError, match="lifting must have the contact's shape"):
        stance_bounces(np.stack([left, right], axis=1), lifting[:10], DT)


def test_swing_scuffs_are_short_contacts_inside_the_other_stance():
    """A run (0.5-s stride, duty 0.3) whose left foot brushes the ground for 20 ms in the
    middle of every right stance: those contacts are found, the classifier calls the gait a
    skip (the scuff breaks the alternation), and without them it is the run again."""
    run = sequence(0.5, 0.3, 0.3, 0.5)
    assert gait_metrics(run, DT).gait == "run"
    scuffed = run.copy()
    t = np.arange(len(run)) * DT
    mid_right = np.isclose((t - 0.25 - 0.07) % 0.5, 0.0, atol=1e-9)  # 70 ms into each stance
    starts = np.flatnonzero(mid_right)
    for i in starts:
        scuffed[i:i + 2, 0] = True
    found = swing_scuffs(scuffed, DT)
    inner = [i for i in starts if 0 < i and i + 2 < len(run)]
    assert [(f, a, b) for f, a, b in found] == [(0, i, i + 2) for i in inner]
    assert gait_metrics(scuffed, DT).gait == "skip"
    cleaned = scuffed.copy()
    for f, a, b in found:
        cleaned[a:b, f] = False
    assert gait_metrics(cleaned, DT).gait == "run"
    # A 40-ms contact is a step, not a scuff; so is a short one that outlasts the other stance.
    long = run.copy()
    long[starts[1]:starts[1] + 4, 0] = True
    assert not swing_scuffs(long, DT)
    late = run.copy()
    end_right = starts[1] + 8  # the right stance (0.25–0.40 s of the stride) ends here
    late[end_right - 1:end_right + 1, 0] = True
    assert not swing_scuffs(late, DT)


@pytest.mark.parametrize("duty, gait", [(0.46, "run"), (0.54, "walk"), (0.42, "run"),
                                        (0.58, "walk")])
def test_walk_and_run_split_at_duty_factor_one_half(duty, gait):
    """Just each side of WALK_DUTY (0.5): a shifted threshold (0.4 or 0.6) fails one case."""
    m = gait_metrics(sequence(1.0, duty, duty, 0.5), 0.01)
    assert m.gait == gait, (duty, m.reason)


@pytest.mark.parametrize("shift, gait", [(0.15, "hop"), (0.25, "skip"), (0.85, "hop"),
                                         (0.75, "skip"), (0.45, "walk"), (0.35, "skip")])
def test_phase_offset_bands_at_their_boundaries(shift, gait):
    """HOP_BAND (0.2) and SYMMETRIC_BAND (0.1) each side of their edges: offsets 0.15 / 0.25
    (a hop band of 0.1 calls 0.15 a skip), 0.45 / 0.35 around the symmetric band."""
    m = gait_metrics(sequence(1.0, 0.62, 0.62, shift), 0.01)
    assert m.gait == gait, (shift, m.phase_offset, m.reason)


def test_the_force_aware_gap_rule_fills_load_breaks_and_keeps_lift_offs():
    """A run whose stances each carry a 50-ms load break (the foot touching, no force): a
    25-N threshold alone splits every stance in two and calls it a skip; the
    force-aware rule (down from > 25 N until the last contact pair) gives the run back, while a
    foot that really leaves the ground, even for one tick, lifts off."""
    pairs = sequence(0.7, 0.35, 0.35, 0.5)
    force = np.where(pairs, 400.0, 0.0)
    for f in (0, 1):
        starts = np.flatnonzero(np.diff(pairs[:, f].astype(int)) == 1) + 1
        for a in starts:
            force[a + 10:a + 15, f] = 2.0  # mid-stance, still touching
    assert gait_metrics(force > 25.0, DT, vx=np.full(len(pairs), 3.5)).gait == "skip"
    down = loaded_contact(pairs, force, 25.0)
    np.testing.assert_array_equal(down, pairs)  # every load break filled, nothing else
    m = gait_metrics(down, DT, vx=np.full(len(down), 3.5))
    assert m.gait == "run", m.reason
    # A real one-tick lift-off ends the stance; the touchdown after it needs the force again.
    p1, f1 = np.array([[1], [1], [0], [1], [1], [1]], bool), np.array([[90], [90], [0], [3],
                                                                      [30], [90]], float)
    assert loaded_contact(p1, f1, 25.0)[:, 0].tolist() == [1, 1, 0, 0, 1, 1]
    # A foot touching with too little force never touches down.
    assert not loaded_contact(np.ones((5, 1), bool), np.full((5, 1), 10.0), 25.0).any()
    with pytest.raises(ValueError, match="one shape"):
        loaded_contact(pairs, force[:, :1], 25.0)


def test_the_swing_phase_in_a_stride_band_ignores_a_slow_sway():
    """A hop (both legs swinging together at 3 Hz) under a larger anti-phase sway of the legs
    at 0.5 Hz: the dominant swing frequency is the sway's, whose offset (1/2) is no hop; with
    the search kept to 0.75 Hz and above (a stride of at most 4 touchdowns of a 3-Hz foot)
    the hop's offset and period come back (rl_v2_s1_8M's replaced file, analysis/hop_or_skip.py)."""
    t = np.arange(0.0, 8.0, DT)
    hop = 0.1 * np.sin(2 * np.pi * 3.0 * t)
    sway = 0.25 * np.sin(2 * np.pi * 0.5 * t)
    feet = np.stack([hop + sway, hop - sway], axis=1)
    body = 1.5 * t  # the torso moves on; the feet with it
    off, period = motion_phase(feet + body[:, None], body, DT)
    assert off == pytest.approx(0.5, abs=0.02) and period == pytest.approx(2.0, rel=0.05)
    off, period = motion_phase(feet + body[:, None], body, DT, min_freq=3.0 / 4)
    assert min(off, 1 - off) < 0.02 and period == pytest.approx(1 / 3.0, rel=0.05)
