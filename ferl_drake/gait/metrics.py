"""Gait metrics from a foot-contact sequence, and a walk/run/skip/hop/stand/fall classifier.

Thresholds (docs/gait.md justifies them against human gait data):

- walk: the legs alternate (phase offset near 1/2) and each foot is down at least half the
  stride (duty factor ≥ 0.5, so there are double-support phases). Human walking has a duty
  factor of ~0.6 and running ~0.3–0.4 (Alexander 1989); the walk–run transition is at
  ~2 m/s, a Froude number of ~0.5 (Alexander 1989; Thorstensson & Roberthson 1987).
- run: the legs alternate and the duty factor is < 0.5 with flight phases.
- skip: the legs alternate asymmetrically (phase offset between 0.2 and 0.4 or 0.6 and 0.8),
  or one foot lands twice in a row often (alternation index < 0.75): a step-hop lands each foot
  twice per stride; more touchdowns per stride mean a bouncing stance (the paper's "leg
  shaking"), reported as ``touchdowns_per_stride``.
- hop: the feet move together (phase offset within 0.2 of 0 or 1: in phase, or one foot
  always just ahead of the other).

Contact gaps of at most 20 ms are chatter and filled first (`debounce`). The phase offset is
that of the feet's fore-aft swing relative to the torso when the torso
position is known (a stance foot's short bounces are not steps), else that of the touchdowns.
- stand: fewer than 0.5 touchdowns per second per foot and speed < 0.2 m/s.
- fall: the record fell (torso 0.4 m below its start).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

G = 9.81
WALK_DUTY = 0.5
ALTERNATION_MIN = 0.75
SYMMETRIC_BAND = 0.1  # |offset − 0.5| below this: symmetric alternation
HOP_BAND = 0.2  # offset within this of 0 or 1: the feet move together
STAND_RATE = 0.5  # touchdowns per second per foot
STAND_SPEED = 0.2  # m/s
SYNC_WINDOW = 0.03  # s: touchdowns of both feet closer than this count as one event
CHATTER_GAP = 0.02  # s: a foot in the air this briefly mid-stance is contact chatter, not a step


@dataclasses.dataclass
class GaitMetrics:
    duration: float
    speed: float  # mean forward velocity (m/s)
    duty_factor: tuple[float, float]  # fraction of time each foot is in contact
    stance_time: tuple[float, float]  # mean complete stance (s)
    swing_time: tuple[float, float]  # mean complete swing (s)
    double_support: float  # fraction of time both feet are down
    flight: float  # fraction of time neither foot is down
    touchdown_rate: tuple[float, float]  # touchdowns per second
    phase_offset: float  # right foot's swing (or touchdown) after the left's, fraction of a stride
    alternation: float  # fraction of touchdown events from the other foot than the last
    stride_time: float  # s, period of the feet's swing (else left touchdown to left touchdown)
    step_length: float  # m, forward distance between consecutive touchdowns of opposite feet
    cadence: float  # steps (touchdowns of either foot) per minute
    froude: float  # speed² / (g · leg length)
    fell: bool
    touchdowns_per_stride: float = float("nan")  # per foot: 1 walk/run, 2 step-hop, more: bouncing
    gait: str = ""
    reason: str = ""
    gait_before_fall: str = ""  # the class of the window before a fall (= gait if none)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def _inner_runs(x: np.ndarray, value: bool) -> list[tuple[int, int]]:
    """[start, end) of the complete runs of `value` (runs touching either end are dropped)."""
    x = x.astype(bool)
    bounds = np.r_[0, np.flatnonzero(np.diff(x.astype(int))) + 1, len(x)]
    return [(a, b) for a, b in zip(bounds[:-1], bounds[1:])
            if x[a] == value and a > 0 and b < len(x)]


def _runs(x: np.ndarray, value: bool, dt: float) -> list[float]:
    """Durations of the complete runs of `value`."""
    return [(b - a) * dt for a, b in _inner_runs(x, value)]


def debounce(contact: np.ndarray, dt: float, max_gap: float = CHATTER_GAP) -> np.ndarray:
    """Contact with the mid-stance gaps of at most `max_gap` filled (chatter of a point-contact
    foot; force-plate gait analysis drops such blips the same way)."""
    out = np.asarray(contact, dtype=bool).copy()
    longest = int(round(max_gap / dt))
    for f in range(out.shape[1]):
        for a, b in _inner_runs(out[:, f], False):
            if b - a <= longest:
                out[a:b, f] = True
    return out


def loaded_contact(pairs: np.ndarray, force: np.ndarray, touchdown_force: float) -> np.ndarray:
    """Contact with a force-aware gap rule (a Schmitt trigger): a foot touches down when its
    normal force first exceeds `touchdown_force` and stays down until it has no contact pair
    left. A load break inside a stance (the foot still touching, its force near 0) is then no
    lift-off; a foot that leaves the ground is, however briefly, and touches down again only
    once it carries the force. `pairs` (N, F) bool: any contact pair of the foot; `force`
    (N, F): its normal force (N)."""
    pairs = np.asarray(pairs, dtype=bool)
    force = np.asarray(force, dtype=float)
    if pairs.shape != force.shape or pairs.ndim != 2:
        raise ValueError(f"pairs and force must have one shape (N, F), got {pairs.shape} "
                         f"and {force.shape}")
    out = np.zeros_like(pairs)
    down = np.zeros(pairs.shape[1], dtype=bool)
    for i in range(len(pairs)):
        down = pairs[i] & (down | (force[i] > touchdown_force))
        out[i] = down
    return out


def touchdowns(contact: np.ndarray) -> list[np.ndarray]:
    """Sample indices where each foot goes from air to contact."""
    c = contact.astype(int)
    return [np.flatnonzero(np.diff(c[:, f]) == 1) + 1 for f in (0, 1)]


def stance_bounces(contact: np.ndarray, lifting: np.ndarray, dt: float
                   ) -> tuple[list[tuple[int, int, int]], int]:
    """Touchdowns that are not steps: (bounces, stances) of a (N, 2) contact sequence, given
    `lifting` (N, 2), when the feedforward lifts each foot. A stance begins with a foot's first
    touchdown since its lift began; each further touchdown before its next lift is a bounce,
    returned as (foot, lift-off index, touchdown index). Chatter is debounced first."""
    c = debounce(np.asarray(contact, dtype=bool), dt)
    lifting = np.asarray(lifting, dtype=bool)
    if lifting.shape != c.shape:
        raise ValueError(f"lifting must have the contact's shape {c.shape}, got {lifting.shape}")
    bounces, stances = [], 0
    for foot, starts in enumerate(touchdowns(c)):
        lift_starts = np.flatnonzero(np.diff(lifting[:, foot].astype(int), prepend=0) == 1)
        landed_since = None  # the lift start (-1: the record's start) since which it landed
        for i in starts:
            last_lift = lift_starts[lift_starts <= i]
            since = int(last_lift[-1]) if len(last_lift) else -1
            if landed_since != since:  # the first landing since the lift began: the step
                landed_since, stances = since, stances + 1
            elif not lifting[i, foot]:
                off = i - 1
                while off > 0 and not c[off - 1, foot]:
                    off -= 1
                bounces.append((foot, off, int(i)))
    return bounces, stances


SCUFF_MAX = 0.03  # s: a contact this short inside the other foot's stance is a scuff, not a step


def swing_scuffs(contact: np.ndarray, dt: float, max_duration: float = SCUFF_MAX
                 ) -> list[tuple[int, int, int]]:
    """A swing foot brushing the ground: (foot, start, end) of each contact of a (N, 2)
    sequence (chatter debounced first) lasting at most `max_duration` that begins and ends
    while the other foot is down. Such a contact is a touchdown to the classifier (it breaks
    the feet's alternation) though the body never rests on that foot."""
    c = debounce(np.asarray(contact, dtype=bool), dt)
    longest = int(round(max_duration / dt))
    out = []
    for foot in (0, 1):
        other = c[:, 1 - foot]
        out += [(foot, a, b) for a, b in _inner_runs(c[:, foot], True)
                if b - a <= longest and other[a - 1:b + 1].all()]
    return sorted(out, key=lambda s: s[1])


def _events(td: list[np.ndarray], dt: float) -> list[tuple[float, int]]:
    """Touchdown events in time order; near-simultaneous touchdowns of both feet → foot 2."""
    ev = sorted([(i * dt, 0) for i in td[0]] + [(i * dt, 1) for i in td[1]])
    merged = []
    for t, f in ev:
        if merged and merged[-1][1] != f and merged[-1][1] != 2 and t - merged[-1][0] < \
                SYNC_WINDOW:
            merged[-1] = (merged[-1][0], 2)
        else:
            merged.append((t, f))
    return merged


def phase_offset(td: list[np.ndarray], dt: float) -> tuple[float, float]:
    """(circular mean of (t_R − t_L)/T_stride over left strides, mean left stride time)."""
    left, right = td[0] * dt, td[1] * dt
    if len(left) < 2 or len(right) < 1:
        return float("nan"), float("nan")
    angles, strides = [], []
    for a, b in zip(left[:-1], left[1:]):
        T = b - a
        after = right[(right >= a - SYNC_WINDOW) & (right < b - SYNC_WINDOW)]
        if len(after):
            angles.append(2 * math.pi * ((after[0] - a) / T))
        strides.append(T)
    if not angles:
        return float("nan"), float(np.mean(strides))
    mean = math.atan2(np.mean(np.sin(angles)), np.mean(np.cos(angles)))
    return (mean / (2 * math.pi)) % 1.0, float(np.mean(strides))


def motion_phase(foot_x: np.ndarray, body_x: np.ndarray, dt: float,
                 min_freq: float = 0.0) -> tuple[float, float]:
    """(phase offset of the right foot's fore-aft swing behind the left's, its period) from
    the cross-spectrum at the dominant frequency of the feet's motion relative to the body,
    searched at `min_freq` (Hz) and above.

    Touchdowns alone mislead when a stance foot bounces (short extra flights that are not
    steps); the swing of each foot relative to the torso does not see those bounces."""
    rel = np.asarray(foot_x, float) - np.asarray(body_x, float)[:, None]
    n = len(rel)
    if n < 8:
        return float("nan"), float("nan")
    X = np.fft.rfft((rel - rel.mean(axis=0)) * np.hanning(n)[:, None], axis=0)
    freq = np.fft.rfftfreq(n, dt)
    power = (np.abs(X) ** 2).sum(axis=1)
    power[freq < max(2.0 / (n * dt), min_freq)] = 0.0  # at least two cycles in the window
    if not power.any():
        return float("nan"), float("nan")
    k = int(np.argmax(power))
    lag = -np.angle(X[k, 1] * np.conj(X[k, 0])) / (2 * math.pi)
    return float(lag % 1.0), float(1.0 / freq[k])


def gait_metrics(contact: np.ndarray, dt: float, vx: np.ndarray | None = None,
                 foot_x: np.ndarray | None = None, leg_length: float = 0.96,
                 fell: bool = False, body_x: np.ndarray | None = None) -> GaitMetrics:
    """Metrics of a (N, 2) boolean contact sequence sampled every `dt`; `vx` (N,) and
    `foot_x` (N, 2) give speed and step length when known; with `body_x` (N,) too, the phase
    offset comes from the feet's swing relative to the body (`motion_phase`) instead of
    from touchdowns."""
    contact = np.asarray(contact, dtype=bool)
    if contact.ndim != 2 or contact.shape[1] != 2:
        raise ValueError(f"contact must have shape (N, 2), got {contact.shape}")
    contact = debounce(contact, dt)
    n = len(contact)
    duration = n * dt
    td = touchdowns(contact)
    events = _events(td, dt)
    singles = [f for _, f in events]
    pairs = list(zip(singles, singles[1:]))
    alternation = (float(np.mean([a != b and a != 2 and b != 2 for a, b in pairs]))
                   if pairs else float("nan"))
    offset, stride = phase_offset(td, dt)
    if foot_x is not None and body_x is not None:
        moving, period = motion_phase(foot_x, body_x, dt)
        if math.isfinite(moving):
            offset, stride = moving, period
    speed = float(np.mean(vx)) if vx is not None and len(vx) else float("nan")
    step_length = float("nan")
    if foot_x is not None and len(events) > 1:
        lengths = []
        for (t0, f0), (t1, f1) in zip(events, events[1:]):
            if f0 != f1 and f0 != 2 and f1 != 2:
                i1 = int(round(t1 / dt))
                lengths.append(foot_x[i1, f1] - foot_x[int(round(t0 / dt)), f0])
        if lengths:
            step_length = float(np.mean(lengths))
    stance = tuple(float(np.mean(r)) if (r := _runs(contact[:, f], True, dt)) else float("nan")
                   for f in (0, 1))
    swing = tuple(float(np.mean(r)) if (r := _runs(contact[:, f], False, dt)) else float("nan")
                  for f in (0, 1))
    m = GaitMetrics(
        duration=duration, speed=speed,
        duty_factor=tuple(float(x) for x in contact.mean(axis=0)),
        stance_time=stance, swing_time=swing,
        double_support=float(np.mean(contact[:, 0] & contact[:, 1])),
        flight=float(np.mean(~contact[:, 0] & ~contact[:, 1])),
        touchdown_rate=tuple(len(x) / duration for x in td),
        phase_offset=offset, alternation=alternation, stride_time=stride,
        step_length=step_length,
        cadence=60.0 * sum(len(x) for x in td) / duration,
        froude=speed ** 2 / (G * leg_length) if math.isfinite(speed) else float("nan"),
        fell=bool(fell),
        touchdowns_per_stride=float(np.mean([len(x) for x in td])) / duration * stride,
    )
    m.gait, m.reason = classify(m)
    m.gait_before_fall = classify(dataclasses.replace(m, fell=False))[0] if fell else m.gait
    return m


def classify(m: GaitMetrics) -> tuple[str, str]:
    """(gait, why) from the metrics; see the module docstring for the thresholds."""
    if m.fell:
        return "fall", "the torso dropped 0.4 m below its start"
    rate = min(m.touchdown_rate)
    if rate < STAND_RATE and not (abs(m.speed) >= STAND_SPEED):
        return "stand", f"{rate:.2f} touchdowns/s per foot and speed {m.speed:.2f} m/s"
    if rate < STAND_RATE or not math.isfinite(m.phase_offset):
        return "hop", "one foot hardly steps: no leg alternation"
    off = m.phase_offset
    if min(off, 1 - off) < HOP_BAND:
        return "hop", f"feet move together (phase offset {off:.2f})"
    symmetric = abs(off - 0.5) < SYMMETRIC_BAND
    if not symmetric or m.alternation < ALTERNATION_MIN:
        return "skip", (f"asymmetric alternation (phase offset {off:.2f}, alternation "
                        f"{m.alternation:.2f}, {m.touchdowns_per_stride:.1f} touchdowns per "
                        "foot per stride)")
    duty = float(np.mean(m.duty_factor))
    if duty >= WALK_DUTY:
        return "walk", f"alternating, duty factor {duty:.2f} ≥ 0.5, double support " \
                       f"{m.double_support:.2f}"
    return "run", f"alternating, duty factor {duty:.2f} < 0.5, flight {m.flight:.2f}"


def rollout_metrics(rollout, skip: float = 1.0) -> GaitMetrics:
    """Metrics of a Rollout after its first `skip` seconds (the start transient)."""
    w = rollout.window(skip, rollout.fell_at if rollout.fell else None)
    if len(w.t) < 10:
        w = rollout
    return gait_metrics(w.contact, w.dt, w.vx, w.foot_position[:, :, 0], w.leg_length,
                        rollout.fell, body_x=w.base_pose[:, 4])
