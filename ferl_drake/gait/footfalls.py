"""Footfall patterns for any number of feet (Hildebrand's gait diagram) and quadruped classes.

For a contact sequence (N samples × F feet) `footfall_pattern` gives each foot's duty factor
(the stance share of its stride), its relative phase (touchdown time after the reference foot's,
as a fraction of the stride, in [0, 1)) and the stride period, averaged over the strides of the
record (Hildebrand 1965, 1977: a symmetric gait is placed by the hind feet's duty factor and the
fore-hind phase lag). `quadruped_gait` names the class of a four-footed pattern from the phase
relations of its foot pairs, feet ordered (left fore, right fore, left hind, right hind):

- **pronk**: all four feet in phase;
- **trot**: each diagonal pair in phase, the two pairs half a stride apart;
- **pace**: each lateral pair in phase, the two pairs half a stride apart;
- **bound**: the fore pair in phase, the hind pair in phase, fore and hind half a stride apart;
- **walk**: a symmetric four-beat gait (left and right of each girdle half a stride apart)
  whose feet are in stance at least half the stride (duty factor ≥ 0.5);
- **gallop**: an asymmetric gait (the two feet of a girdle neither together nor half a stride
  apart: a leading and a trailing foot);
- "irregular" otherwise. Two phases are "together" within PHASE_TOL (0.1 of a stride) and
  "half a stride apart" within PHASE_TOL of 0.5.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ferl_drake.gait.metrics import debounce, touchdowns

PHASE_TOL = 0.1  # of a stride: two footfalls closer than this are simultaneous
WALK_DUTY = 0.5  # a symmetric gait with every foot in stance ≥ half the stride is a walk
QUADRUPED_CLASSES = ("walk", "trot", "pace", "bound", "pronk", "gallop", "irregular")


@dataclasses.dataclass
class FootfallPattern:
    duty: np.ndarray  # (F,) stance fraction of each foot's stride
    phase: np.ndarray  # (F,) touchdown phase after the reference foot's, in [0, 1)
    period: float  # s, the reference foot's mean stride time
    strides: int  # strides of the reference foot the means are over

    def to_dict(self) -> dict:
        return {"duty": self.duty.tolist(), "phase": self.phase.tolist(),
                "period": self.period, "strides": self.strides}


def circular_mean(phases) -> float:
    """The mean of phases in [0, 1) on the circle (0.95 and 0.05 average to 0, not 0.5)."""
    z = np.exp(2j * np.pi * np.asarray(phases, float)).mean()
    return float((np.angle(z) / (2 * np.pi)) % 1.0)


def footfall_pattern(contact, dt: float, reference: int = 0) -> FootfallPattern:
    """Duty factors, relative phases and stride period of a (N, F) contact sequence (chatter
    debounced as in the gait metrics). Raises ValueError when the reference foot has fewer
    than two strides or a foot never touches down."""
    c = debounce(np.asarray(contact, bool), dt)
    if c.ndim != 2 or c.shape[1] < 1:
        raise ValueError(f"contact must be (samples, feet), got shape {c.shape}")
    tds = touchdowns(c) if c.shape[1] == 2 else \
        [np.flatnonzero(np.diff(c[:, f].astype(int)) == 1) + 1 for f in range(c.shape[1])]
    ref = tds[reference]
    if len(ref) < 3:
        raise ValueError(f"foot {reference} has {max(0, len(ref) - 1)} strides; at least 2 "
                         f"are needed")
    a, b = ref[0], ref[-1]
    period = float(np.mean(np.diff(ref))) * dt
    duty = c[a:b].mean(axis=0)
    phase = np.zeros(c.shape[1])
    for f, td in enumerate(tds):
        td = td[(td >= a) & (td < b)]
        if not len(td):
            raise ValueError(f"foot {f} never touches down within the reference's strides")
        # each touchdown's phase within the reference stride it falls in
        k = np.searchsorted(ref, td, side="right") - 1
        k = np.clip(k, 0, len(ref) - 2)
        ph = (td - ref[k]) / (ref[k + 1] - ref[k])
        phase[f] = circular_mean(ph)
    return FootfallPattern(duty, phase, period, int(len(ref) - 1))


def _dist(a: float, b: float) -> float:
    """Circular distance of two phases, in [0, 0.5]."""
    d = abs(a - b) % 1.0
    return min(d, 1.0 - d)


def quadruped_gait(p: FootfallPattern) -> str:
    """The class of a four-footed pattern, feet (LF, RF, LH, RH); see the module doc."""
    if len(p.phase) != 4:
        raise ValueError(f"a quadruped pattern has 4 feet, got {len(p.phase)}")
    lf, rf, lh, rh = p.phase
    together = lambda a, b: _dist(a, b) < PHASE_TOL  # noqa: E731
    half = lambda a, b: abs(_dist(a, b) - 0.5) < PHASE_TOL  # noqa: E731
    if all(together(x, lf) for x in (rf, lh, rh)):
        return "pronk"
    if together(lf, rh) and together(rf, lh) and half(lf, rf):
        return "trot"
    if together(lf, lh) and together(rf, rh) and half(lf, rf):
        return "pace"
    if together(lf, rf) and together(lh, rh) and half(lf, lh):
        return "bound"
    if half(lf, rf) and half(lh, rh):
        return "walk" if float(np.min(p.duty)) >= WALK_DUTY else "irregular"
    if not (together(lf, rf) or half(lf, rf)) or not (together(lh, rh) or half(lh, rh)):
        return "gallop"
    return "irregular"
