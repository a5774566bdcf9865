"""How an episode falls: the torso's lean, the direction it tips, the onset of the fall.

Series are per control tick, columns `COLUMNS`: height above the start (m), the leans forward
and to the left (rad), forward speed, the feedforward state k_p, the two contact flags, the
tilt from vertical and the tilt's direction (rad). `fall_anatomy` reads the falls of a set of
episodes against the band the episodes that did not fall keep.
"""

from __future__ import annotations

import math

import numpy as np

COLUMNS = ("height", "forward", "left", "vx", "k_p", "left_contact", "right_contact", "tilt",
           "azimuth")
BAND_KEYS = ("height", "forward", "left")
TIPPED = math.radians(25.0)  # a torso tilted less has not tipped over
BAND_PERCENTILES = (0.5, 99.5)
STATE_NAMES = {0: "left lift", 1: "double stance", 2: "right lift", 3: "double stance"}
SECTORS = ("forward", "forward-left", "left", "backward-left", "backward", "backward-right",
           "right", "forward-right")


def lean(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float, float]:
    """The torso's lean forward (+x) and to the left (+y), rad: its up axis projected on the
    x–z and y–z planes (pitch and −roll for small angles, no gimbal lock past 90°); its tilt
    from vertical and the tilt's direction (0 forward, +π/2 left), rad."""
    zx, zy = 2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx)
    zz = 1 - 2 * (qx * qx + qy * qy)
    return (math.atan2(zx, zz), math.atan2(zy, zz), math.acos(max(-1.0, min(1.0, zz))),
            math.atan2(zy, zx))


def direction_name(azimuth: float) -> str:
    """The 45° sector of a tilt direction (rad; 0 forward, +π/2 left)."""
    return SECTORS[int(round(math.degrees(azimuth) / 45.0)) % 8]


def fall_anatomy(episodes: list[tuple[np.ndarray, bool]], dt: float, settle: float = 1.0,
                 window: float = 1.5) -> dict:
    """Each fall of `episodes` ((series, fell) pairs): its time, the direction the torso tips
    (where its tilt first passes TIPPED after the onset; "sinks" if never: the legs fold under
    an upright torso), the onset (the last tick with height and leans all inside the band of
    the episodes that did not fall, their BAND_PERCENTILES after `settle` s), the feedforward
    state there and whether the foot it lifts was still down; the last `window` s of height
    and leans of each fall. No band (every episode fell): the onset is the first tick."""
    if not episodes:
        raise ValueError("fall_anatomy needs at least one episode")
    for r, _ in episodes:
        if r.ndim != 2 or r.shape[1] != len(COLUMNS) or len(r) == 0:
            raise ValueError(f"each episode's series must be (ticks, {len(COLUMNS)}) columns "
                             f"{COLUMNS}, got shape {r.shape}")
    skip = int(round(settle / dt))
    steady = [r[skip:] for r, fell in episodes if not fell and len(r) > skip]
    idx = [COLUMNS.index(k) for k in BAND_KEYS]
    band = None
    if steady:
        s = np.concatenate(steady)
        band = {k: np.percentile(s[:, i], BAND_PERCENTILES).tolist() for k, i in
                zip(BAND_KEYS, idx)}
    falls, traces = [], []
    tilt, az, kp = (COLUMNS.index(k) for k in ("tilt", "azimuth", "k_p"))
    for ep, (r, fell) in enumerate(episodes):
        if not fell:
            continue
        onset = 0
        if band is not None:
            inside = np.all([(band[k][0] <= r[:, i]) & (r[:, i] <= band[k][1])
                             for k, i in zip(BAND_KEYS, idx)], axis=0)
            onset = int(np.flatnonzero(inside)[-1]) if inside.any() else 0
        tipped = np.flatnonzero(r[onset:, tilt] > TIPPED)
        direction = (direction_name(r[onset + tipped[0], az]) if len(tipped)
                     else "sinks (upright torso)")
        k_p = int(r[onset, kp])
        lifting = {0: COLUMNS.index("left_contact"), 2: COLUMNS.index("right_contact")}.get(k_p)
        falls.append({"episode": ep, "time": round(len(r) * dt, 6), "direction": direction,
                      "tilt_at_fall_deg": math.degrees(r[-1, tilt]),
                      "onset_before": round((len(r) - 1 - onset) * dt, 6),
                      "onset_state": STATE_NAMES[k_p],
                      "lifting_foot_down": None if lifting is None else bool(r[onset, lifting]),
                      "vx_at_onset": float(r[onset, COLUMNS.index("vx")])})
        traces.append(np.round(r[-int(round(window / dt)):, idx], 4).tolist())  # for figures
    return {"episodes": len(episodes), "falls": falls, "band": band, "traces": traces}


def lift_lean(episodes: list[tuple[np.ndarray, bool]], dt: float, settle: float = 2.5,
              before_fall: float = 1.5) -> dict:
    """How the torso's forward lean changes over each side's lift: for every complete left
    and right lift (a run of k_p 0 or 2) after `settle` s and, in an episode that fell, ended
    `before_fall` s before its fall, the lean forward at its last tick less at the tick
    before its first.
    {side: [mean, standard error, lifts]} in degrees. A gait that is its own mirror image
    half a cycle on leans the same over both lifts; one that rocks the torso once per stride
    leans forward over one and back over the other."""
    kp, fwd = COLUMNS.index("k_p"), COLUMNS.index("forward")
    changes = {0: [], 2: []}
    for r, fell in episodes:
        end = len(r) - (int(round(before_fall / dt)) if fell else 0)
        k = np.rint(r[:end, kp]).astype(int)
        i = int(round(settle / dt))
        while 0 < i < end and k[i] == k[i - 1]:  # start at a state change: whole lifts only
            i += 1
        while i < end:
            j = i
            while j < end and k[j] == k[i]:
                j += 1
            if j < end and k[i] in changes:  # a lift that ended before the series did
                # from the tick before its first to its last: the lean over its ticks
                changes[k[i]].append(math.degrees(r[j - 1, fwd] - r[max(i - 1, 0), fwd]))
            i = j
    out = {}
    for side, name in ((0, "left"), (2, "right")):
        c = np.array(changes[side])
        out[name] = ([float(c.mean()), float(c.std(ddof=1) / math.sqrt(len(c))) if len(c) > 1
                      else float("nan"), len(c)] if len(c) else [float("nan"), float("nan"), 0])
    return out
