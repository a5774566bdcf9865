"""Human-likeness, measured: per-stride gait markers against human walking and running ranges.

Markers (per left stride, from touchdown to the next stride-starting touchdown, then the mean
with a bootstrap 95 % interval over strides): duty factor, double-support and flight fractions,
stance-knee flexion (the knee's mean flexion over the middle third of stance), knee and hip
sagittal ranges of motion, ankle plantarflexion at push-off (its peak over late stance,
relative to its mid-stance angle), Froude number, stride length per leg length, stride
frequency, stride-time CV, torso pitch, and the left/right step-time symmetry index. The
human ranges are in ``models/human_gait_references.json`` with their sources
(docs/humanlike.md).
"""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np

from ferl_drake.gait.metrics import debounce
from ferl_drake.gait.stride import _roll_pitch, stride_events
from ferl_drake.resources import data_dir

G = 9.81
# Canonical joint order (ferl_drake.model.JOINT_NAMES): left hip roll, hip pitch, knee, ankle,
# then the right leg. Ankle positive = dorsiflexion (docs/model.md).
L_HIP, L_KNEE, L_ANKLE = 1, 2, 3
R_HIP, R_KNEE, R_ANKLE = 5, 6, 7
# The paper's two statements, as checks with their criteria (docs/humanlike.md).
STRAIGHT_STANCE_MAX_DEG = 25.0  # human walking's stance knee stays below ~20–25°
PUSHOFF_MIN_DEG = 10.0  # human toe-off plantarflexes the ankle by ≥ ~10–20°
CURVE_JOINTS = ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")


def load_references(path=None) -> dict:
    """The human reference ranges; checks their format and that every entry names a source."""
    path = path or data_dir() / "human_gait_references.json"
    data = json.loads(open(path).read())
    if data.get("format") != "ferl_drake.human_gait_references.v1":
        raise ValueError(f"{path} is not a ferl_drake.human_gait_references.v1 file")
    for gait in ("walk", "run"):
        for name, entry in data[gait].items():
            lo, hi = entry["range"]
            if not lo <= hi or entry["source"] not in data["sources"]:
                raise ValueError(f"{path}: {gait}.{name} needs lo <= hi and a known source")
        curves = data.get("curves", {}).get(gait, {})
        if curves and curves.get("source") not in data["sources"]:
            raise ValueError(f"{path}: curves.{gait} needs a known source")
        for joint in CURVE_JOINTS:
            if joint not in curves:
                continue
            pct = [p[0] for p in curves[joint]]
            if pct[0] != 0 or pct[-1] != 100 or any(b <= a for a, b in zip(pct, pct[1:])):
                raise ValueError(f"{path}: curves.{gait}.{joint} must run from 0 to 100 % of "
                                 f"the cycle in increasing order")
    return data


def references_digest(references: dict | None = None) -> str:
    """SHA-256 of the marker ranges `judge` reads (each gait's markers, ranges and sources): a
    table judged against other ranges, or against fewer markers, is stale when it differs."""
    refs = references or load_references()
    ranges = {gait: refs[gait] for gait in ("walk", "run")}
    return hashlib.sha256(json.dumps(ranges, sort_keys=True).encode()).hexdigest()


def human_curve(gait: str, joint: str, percent, references: dict | None = None):
    """(angle, band) in degrees of the typical human curve of `joint` (hip_flexion_deg,
    knee_flexion_deg, ankle_dorsiflexion_deg) for `gait` at `percent` of the cycle: a
    periodic cubic interpolation of the reference's key points; None if there is none."""
    refs = references or load_references()
    curves = refs.get("curves", {}).get(gait, {})
    if joint not in curves:
        return None
    pts = np.array(curves[joint], float)
    x = np.asarray(percent, float) % 100
    # Catmull-Rom through the key points, wrapped so the curve closes at 100 % = 0 %.
    xs = np.r_[pts[-2, 0] - 100, pts[:, 0], pts[1, 0] + 100]
    ys = np.r_[pts[-2, 1], pts[:, 1], pts[1, 1]]
    i = np.clip(np.searchsorted(xs, x, side="right") - 1, 1, len(xs) - 3)
    t = (x - xs[i]) / (xs[i + 1] - xs[i])
    m0 = (ys[i + 1] - ys[i - 1]) / (xs[i + 1] - xs[i - 1]) * (xs[i + 1] - xs[i])
    m1 = (ys[i + 2] - ys[i]) / (xs[i + 2] - xs[i]) * (xs[i + 1] - xs[i])
    h = ((2 * t ** 3 - 3 * t ** 2 + 1) * ys[i] + (t ** 3 - 2 * t ** 2 + t) * m0
         + (-2 * t ** 3 + 3 * t ** 2) * ys[i + 1] + (t ** 3 - t ** 2) * m1)
    return h, float(curves["band_deg"])


def _ci(values, resamples: int = 1000, seed: int = 0) -> tuple[float, float, float]:
    x = np.asarray([v for v in values if math.isfinite(v)], float)
    if len(x) == 0:
        return (float("nan"),) * 3
    if len(x) == 1:
        return (float(x[0]), float("nan"), float("nan"))
    means = x[np.random.default_rng(seed).integers(0, len(x), (resamples, len(x)))].mean(1)
    return (float(x.mean()), float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5)))


def stride_markers(rollout, skip: float = 1.0) -> list[dict]:
    """The markers of every complete left stride of a rollout."""
    events = stride_events(rollout, 0, skip)
    contact = debounce(np.asarray(rollout.contact, bool), rollout.dt)
    q = np.degrees(rollout.joint_angles)
    _, pitch = _roll_pitch(rollout.base_pose[:, :4])
    feet_z = rollout.foot_position[:, :, 2]
    out = []
    for a, b in zip(events, events[1:]):
        c = contact[a:b]
        left = c[:, 0]
        off = np.flatnonzero(~left)
        if len(off) == 0 or len(c) < 4:
            continue
        toe_off = int(off[0])  # first sample of the left swing
        mid = slice(toe_off // 3, max(toe_off // 3 + 1, 2 * toe_off // 3))
        duration = (b - a) * rollout.dt
        # Right touchdown inside the stride splits it into the left and right steps.
        right_td = np.flatnonzero(c[1:, 1] & ~c[:-1, 1])
        step_l = (right_td[0] + 1) * rollout.dt if len(right_td) else float("nan")
        step_r = duration - step_l
        x = rollout.base_pose[[a, b], 4]
        out.append({
            "duty_factor": float(left.mean()),
            "double_support": float(np.mean(c[:, 0] & c[:, 1])),
            "flight": float(np.mean(~c[:, 0] & ~c[:, 1])),
            "stance_knee_flexion_deg": float(np.mean(q[a:b][mid, L_KNEE])),
            "knee_rom_deg": float(np.ptp(q[a:b, L_KNEE])),
            "hip_rom_deg": float(np.ptp(q[a:b, L_HIP])),
            # Plantarflexion = −dorsiflexion: its peak over late stance (the last third, to
            # the toe-off sample) relative to mid-stance.
            "pushoff_plantarflexion_deg": float(np.mean(q[a:b][mid, L_ANKLE]) - np.min(
                q[a + 2 * toe_off // 3:a + toe_off + 1, L_ANKLE])),
            "speed": float(np.mean(rollout.vx[a:b])),
            "stride_time_s": duration,
            "stride_frequency_hz": 1.0 / duration,
            "stride_length_per_leg": float(abs(x[1] - x[0]) / rollout.leg_length),
            "torso_pitch_deg": float(np.degrees(np.mean(pitch[a:b]))),
            "step_time_symmetry": float(2 * abs(step_l - step_r) / (step_l + step_r))
            if math.isfinite(step_l) else float("nan"),
            "step_length_symmetry": _step_length_symmetry(rollout, a, b, right_td),
            # Late-stance impulse of the left foot's contact force, per body weight × stride.
            "pushoff_impulse": float(np.sum(rollout.contact_force[a + 2 * toe_off // 3:
                                                                  a + toe_off, 0])
                                     * rollout.dt / (ROBOT_MASS * G * duration)),
            "swing_clearance_per_leg": float(
                (np.max(feet_z[a + toe_off:b, 0]) - np.mean(feet_z[a:b][mid, 0]))
                / rollout.leg_length),
        })
    return out


ROBOT_MASS = 49.0  # kg (docs/model.md)


def _step_length_symmetry(rollout, a: int, b: int, right_td) -> float:
    """2 |L − R| / (L + R) of the two step lengths of a stride (how far each touchdown lands
    ahead of the other foot), NaN without a right touchdown inside it or unless both steps go
    forward: the index is defined for two forward steps, and a skip's foot that lands level
    with or behind the other would divide by a stride length near zero (indices of −300)."""
    if not len(right_td):
        return float("nan")
    r = a + int(right_td[0]) + 1
    x = rollout.foot_position[:, :, 0]
    step_r, step_l = x[r, 1] - x[a, 0], x[b, 0] - x[r, 1]
    if min(step_l, step_r) < MIN_STEP:
        return float("nan")
    return float(2 * abs(step_l - step_r) / (step_l + step_r))


MIN_STEP = 0.01  # m: a shorter step (or one backwards) counts as no step


def humanlike_markers(rollout, skip: float = 1.0) -> dict:
    """marker → (mean, lo, hi) over the strides, plus the derived Froude number and CV."""
    strides = stride_markers(rollout, skip)
    if len(strides) < 3:
        return {"strides": len(strides), "error": f"{len(strides)} complete strides; the "
                "markers need at least 3"}
    names = [k for k in strides[0]]
    m = {k: _ci([s[k] for s in strides]) for k in names}
    v = m["speed"][0]
    m["froude"] = (v * v / (G * rollout.leg_length), float("nan"), float("nan"))
    times = np.array([s["stride_time_s"] for s in strides])
    m["stride_time_cv"] = (float(times.std() / times.mean()), float("nan"), float("nan"))
    m["strides"] = len(strides)
    return m


def judge(markers: dict, gait: str, references: dict | None = None) -> list[dict]:
    """Each marker against the human range for `gait` ('walk' or 'run'; others: the nearer of
    the two by duty factor). Rows: marker, value, interval, range, inside (None where the
    value is NaN), source."""
    refs = references or load_references()
    if gait not in ("walk", "run"):
        gait = "walk" if markers["duty_factor"][0] >= 0.5 else "run"
    rows = []
    for name, entry in refs[gait].items():
        if name not in markers:
            continue
        value, lo, hi = markers[name]
        r_lo, r_hi = entry["range"]
        rows.append({"marker": name, "value": value, "ci": (lo, hi), "reference": gait,
                     "range": (r_lo, r_hi),
                     # None: the marker is NaN, not measurable on these strides
                     "inside": bool(r_lo <= value <= r_hi) if math.isfinite(value) else None,
                     "source": entry["source"]})
    return rows


def paper_statements(markers: dict) -> dict:
    """The paper's humanlike claims for FERL, judged: "the stance leg keeps relatively
    straight" and "a significant foot push-off is observed" (plantarflexion over late stance)."""
    knee = markers["stance_knee_flexion_deg"][0]
    push = markers["pushoff_plantarflexion_deg"][0]
    return {"straight_stance_leg": {"value_deg": knee, "criterion": f"mid-stance knee flexion "
                                    f"≤ {STRAIGHT_STANCE_MAX_DEG:.0f}°",
                                    "holds": bool(knee <= STRAIGHT_STANCE_MAX_DEG)},
            "push_off": {"value_deg": push, "criterion": f"ankle plantarflexion from "
                         f"mid-stance to its late-stance peak ≥ {PUSHOFF_MIN_DEG:.0f}°",
                         "holds": bool(push >= PUSHOFF_MIN_DEG)}}
