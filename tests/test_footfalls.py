"""Hildebrand footfall patterns and quadruped gait classes on synthetic sequences of each."""

import numpy as np
import pytest

from ferl_drake.gait.footfalls import PHASE_TOL, footfall_pattern, quadruped_gait

DT, PERIOD = 0.01, 0.5


def synthetic(phases, duty, strides=8, jitter=0.0, seed=0):
    """(N, 4) contact: foot f in stance for duty·T from phase_f·T of each stride."""
    rng = np.random.default_rng(seed)
    n = int(round(strides * PERIOD / DT))
    c = np.zeros((n, len(phases)), bool)
    for f, (ph, du) in enumerate(zip(phases, np.broadcast_to(duty, len(phases)))):
        for k in range(-1, strides + 1):
            start = (k + ph + jitter * rng.normal()) * PERIOD
            a, b = int(round(start / DT)), int(round((start + du * PERIOD) / DT))
            c[max(a, 0):max(min(b, n), 0), f] = True
    return c


@pytest.mark.parametrize("gait, phases, duty", [
    ("walk", (0.0, 0.5, 0.75, 0.25), 0.7),   # lateral-sequence walk (LF, RF, LH, RH)
    ("trot", (0.0, 0.5, 0.5, 0.0), 0.45),
    ("pace", (0.0, 0.5, 0.0, 0.5), 0.45),
    ("bound", (0.0, 0.0, 0.5, 0.5), 0.3),
    ("pronk", (0.0, 0.0, 0.0, 0.0), 0.3),
    ("gallop", (0.0, 0.2, 0.55, 0.7), 0.3),  # transverse gallop: leading/trailing feet
])
def test_each_class_is_recognized(gait, phases, duty):
    c = synthetic(phases, duty, jitter=0.01)
    p = footfall_pattern(c, DT)
    assert p.period == pytest.approx(PERIOD, rel=0.05)
    np.testing.assert_allclose(p.duty, duty, atol=0.05)
    for f, ph in enumerate(phases):  # phases after LF's, circularly
        d = abs(p.phase[f] - ph) % 1
        assert min(d, 1 - d) < 0.05
    assert quadruped_gait(p) == gait


def test_boundaries_of_the_phase_tolerance_and_the_walk_duty():
    # A trot whose diagonal partners land just inside / outside PHASE_TOL apart.
    inside = footfall_pattern(synthetic((0.0, 0.5, 0.5 + PHASE_TOL - 0.04, 0.0), 0.45), DT)
    outside = footfall_pattern(synthetic((0.0, 0.5, 0.5 + PHASE_TOL + 0.06, 0.0), 0.45), DT)
    assert quadruped_gait(inside) == "trot" and quadruped_gait(outside) != "trot"
    # A symmetric four-beat sequence is a walk only with every foot in stance ≥ half the stride.
    assert quadruped_gait(footfall_pattern(synthetic((0, 0.5, 0.75, 0.25), 0.55), DT)) == "walk"
    assert quadruped_gait(footfall_pattern(synthetic((0, 0.5, 0.75, 0.25), 0.4), DT)) != "walk"


def test_too_few_strides_and_wrong_shapes_are_named():
    with pytest.raises(ValueError, match="strides; at least 2"):
        footfall_pattern(synthetic((0, 0.5, 0.5, 0), 0.4, strides=1), DT)
    c = synthetic((0, 0.5, 0.5, 0), 0.4)
    c[:, 3] = False
    with pytest.raises(ValueError, match="foot 3 never touches down"):
        footfall_pattern(c, DT)
    with pytest.raises(ValueError, match="4 feet"):
        quadruped_gait(footfall_pattern(synthetic((0, 0.5), 0.6), DT))
