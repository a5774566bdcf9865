"""Stride-to-stride (data-driven) stability of recorded gaits, as gait biomechanics measures it.

Learned gaits are irregular: no return map of the closed loop converges to a fixed point, yet a
gait can be orbitally stable in the statistical sense. The methods here estimate that from many
recorded strides:

- ``floquet_from_strides``: the section states of consecutive strides (torso velocities in the
  heading frame, torso roll/pitch, joint angles and velocities), z-scored and reduced to their
  leading principal components, and a least-squares linear map of deviations from the mean,
  Δ_{k+1} ≈ J Δ_k (Hurmuzlu & Basdogan 1994; Dingwell & Kang 2007). Its eigenvalues estimate
  the Floquet multipliers; max |λ| < 1 means deviations shrink from one stride to the next.
  The regression estimate is biased with few strides and noise (Ahn & Hogan 2015), so each
  estimate comes with a shuffled-order baseline (the same states, the stride order destroyed:
  what max |λ| the fit gives without any dynamics), a residual-bootstrap 95 % interval and split
  halves; a minimum number of strides per state dimension is enforced.
- ``divergence_exponent``: Rosenstein's largest local divergence exponent of a delay-embedded
  signal, per stride (the complementary, non-linear measure; Dingwell & Cusumano 2000).
- ``stride_time_cv``: the stride-time coefficient of variation.

docs/gait.md#stride-to-stride-stability explains the assumptions and limits.
"""

from __future__ import annotations

import dataclasses

import numpy as np

MIN_STRIDES_PER_DIM = 4  # strides per fitted dimension: fewer and the fit is mostly noise
MIN_STRIDES = 20
BOOTSTRAP = "residual"  # how intervals are resampled; results made before it say none (pairs)


def older_bootstrap(estimate: dict) -> bool:
    """Whether a stored stride estimate (``StrideFloquet.to_dict``) was made before its interval
    came from BOOTSTRAP (its stride pairs were resampled): a cached result to re-run or mark."""
    return estimate.get("bootstrap") != BOOTSTRAP


class TooFewStrides(ValueError):
    """Not enough strides for the fit the caller asked for (the message says how many)."""


@dataclasses.dataclass
class StrideFloquet:
    max_multiplier: float  # max |λ| of the fitted stride-to-stride map
    interval: tuple[float, float]  # residual-bootstrap 95 % of max |λ|
    baseline: float  # mean max |λ| with the stride order shuffled (no dynamics)
    baseline_interval: tuple[float, float]  # its 2.5–97.5 % over the shuffles
    halves: tuple[float, float]  # max |λ| of the first and the second half of the strides
    multipliers: np.ndarray  # all eigenvalues (complex)
    strides: int  # section states used (consecutive pairs: strides − 1)
    dims: int  # principal components kept
    explained: float  # variance fraction they explain
    bootstrap: str = BOOTSTRAP  # how the interval was resampled

    @property
    def above_baseline(self) -> bool:
        """The estimate's interval lies above the shuffled baseline's: dynamics, not noise."""
        return self.interval[0] > self.baseline_interval[1]

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["multipliers"] = [[float(z.real), float(z.imag)] for z in self.multipliers]
        d["above_baseline"] = self.above_baseline
        return d


def _fit(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Jᵀ, D): the least-squares map X[k+1] − m ≈ J (X[k] − m) and the deviations D = X − m."""
    D = X - X.mean(axis=0)
    J_t, *_ = np.linalg.lstsq(D[:-1], D[1:], rcond=None)  # D[1:] ≈ D[:-1] Jᵀ
    return J_t, D


def _fit_max(X: np.ndarray) -> tuple[float, np.ndarray]:
    """max |λ| and the eigenvalues of the least-squares map X[k+1] − m ≈ J (X[k] − m)."""
    eig = np.linalg.eigvals(_fit(X)[0].T)
    return float(np.max(np.abs(eig))), eig


def _reduce(states: np.ndarray, dims: int | None, variance: float) -> tuple[np.ndarray, int,
                                                                          float]:
    """z-scored states projected on their leading principal components."""
    std = states.std(axis=0)
    keep = std > 1e-9 * max(1.0, float(std.max()))  # constant coordinates carry nothing
    Z = (states[:, keep] - states[:, keep].mean(axis=0)) / std[keep]
    _, s, Vt = np.linalg.svd(Z, full_matrices=False)
    frac = s ** 2 / np.sum(s ** 2)
    if dims is None:
        dims = int(np.searchsorted(np.cumsum(frac), variance) + 1)
    cap = max(1, (len(states) - 1) // MIN_STRIDES_PER_DIM)
    dims = max(1, min(dims, cap, Z.shape[1]))
    return Z @ Vt[:dims].T, dims, float(np.sum(frac[:dims]))


def floquet_from_strides(states, dims: int | None = None, variance: float = 0.9,
                         resamples: int = 500, shuffles: int = 200,
                         seed: int = 0) -> StrideFloquet:
    """Stride-to-stride multipliers of (N, d) section states of N consecutive strides.

    ``dims``: principal components to keep (default: enough for ``variance`` of the variance,
    at most (N − 1) / MIN_STRIDES_PER_DIM).
    """
    states = np.asarray(states, float)
    if states.ndim != 2:
        raise ValueError(f"states must be (strides, dims), got shape {states.shape}")
    if not np.all(np.isfinite(states)):
        raise ValueError("states contain NaN or inf")
    n = len(states)
    if n < MIN_STRIDES:
        raise TooFewStrides(f"{n} strides; the stride-to-stride fit needs at least "
                            f"{MIN_STRIDES} (a 30 s rollout has 40–80)")
    X, dims, explained = _reduce(states, dims, variance)
    J_t, D = _fit(X)
    eig = np.linalg.eigvals(J_t.T)
    lam = float(np.max(np.abs(eig)))
    rng = np.random.default_rng(seed)
    A = D[:-1]
    E = D[1:] - A @ J_t
    E -= E.mean(axis=0)
    boot = []
    # Residual bootstrap: the recorded strides stay the regressors and the fit's residuals are
    # resampled. Resampling stride pairs instead repeats strides, which inflates max |λ|: its
    # interval missed the true multiplier in about half of synthetic fits with 4–5 strides a
    # dimension (tests/test_stride.py), and excluded its own estimate on recorded gaits.
    for _ in range(resamples):
        Jb, *_ = np.linalg.lstsq(A, A @ J_t + E[rng.integers(0, n - 1, n - 1)], rcond=None)
        boot.append(np.max(np.abs(np.linalg.eigvals(Jb.T))))
    shuffled = [_fit_max(X[rng.permutation(n)])[0] for _ in range(shuffles)]
    half = n // 2
    halves = tuple(_fit_max(part)[0] if len(part) > dims + 2 else float("nan")
                   for part in (X[:half], X[half:]))
    return StrideFloquet(
        max_multiplier=lam, interval=(float(np.percentile(boot, 2.5)),
                                      float(np.percentile(boot, 97.5))),
        baseline=float(np.mean(shuffled)),
        baseline_interval=(float(np.percentile(shuffled, 2.5)),
                           float(np.percentile(shuffled, 97.5))),
        halves=halves, multipliers=eig, strides=n, dims=dims, explained=explained)


# -- section states of a rollout -------------------------------------------------------------
def _yaw(quat_wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = quat_wxyz.T
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _roll_pitch(quat_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w, x, y, z = quat_wxyz.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    return roll, pitch


def state_features(rollout) -> np.ndarray:
    """(N, 24) per sample: torso linear and angular velocity in the heading (yaw) frame, torso
    roll and pitch, 8 joint angles, 8 joint velocities. Position and heading are left out:
    the gait is neutral to them."""
    q = rollout.base_pose[:, :4]
    yaw = _yaw(q)
    c, s = np.cos(yaw), np.sin(yaw)

    def heading(v):
        return np.column_stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 2]])

    w, v = rollout.base_velocity[:, :3], rollout.base_velocity[:, 3:]
    roll, pitch = _roll_pitch(q)
    return np.column_stack([heading(v), heading(w), roll, pitch, rollout.joint_angles,
                            rollout.joint_velocities])


START_FROM_REST = 2.5  # s: the acceleration from standing, left out of stride statistics
MIN_SUPPORT = 0.1  # s the other foot carries the robot alone for a touchdown to start a stride


def stride_starts(contact: np.ndarray, dt: float, foot: int = 0) -> np.ndarray:
    """Sample indices of one foot's stride-starting touchdowns in a (N, 2) contact sequence
    (chatter debounced as in the gait metrics).

    A touchdown starts a new stride when, since the last one that did, the other foot touched
    down, or carried the robot alone (the own foot in the air, the other in contact) for at
    least MIN_SUPPORT s: the second rule counts a touchdown while the other foot is still down
    from a long stance (at the start from rest it never lifted), the first keeps a re-landing
    of the stance foot (a bounce) from starting a stride."""
    from ferl_drake.gait.metrics import debounce, touchdowns

    contact = debounce(np.asarray(contact, bool), dt)
    both = touchdowns(contact)
    own, other = np.asarray(both[foot], int), np.asarray(both[1 - foot], int)
    alone = (~contact[:, foot]) & contact[:, 1 - foot]
    need = max(1, int(round(MIN_SUPPORT / dt)))
    kept = []
    for i in own:
        if not kept or np.any((other > kept[-1]) & (other <= i)) or \
                alone[kept[-1]:i].sum() >= need:
            kept.append(i)
    return np.asarray(kept, int)


def stride_events(rollout, foot: int = 0, skip: float = START_FROM_REST) -> np.ndarray:
    """Sample indices of the stride-starting touchdowns of one foot (0 left, 1 right) after
    `skip` seconds (default: the start from rest left out) and before a fall."""
    kept = stride_starts(rollout.contact, rollout.dt, foot)
    td = np.asarray(kept, int)
    end = rollout.fell_at if rollout.fell else np.inf
    t = rollout.t[td] if len(td) else np.array([])
    return td[(t >= skip) & (t < end - 0.2)]


def section_states(rollout, phase: float = 0.0, foot: int = 0,
                   skip: float = START_FROM_REST) -> np.ndarray:
    """State features at `phase` ∈ [0, 1) of each stride (touchdown to touchdown of `foot`)."""
    if not 0 <= phase < 1:
        raise ValueError(f"phase must be in [0, 1), got {phase}")
    events = stride_events(rollout, foot, skip)
    feats = state_features(rollout)
    idx = [int(round(a + phase * (b - a))) for a, b in zip(events, events[1:])]
    return feats[idx] if idx else np.zeros((0, feats.shape[1]))


def stride_time_cv(rollout, foot: int = 0, skip: float = START_FROM_REST) -> float:
    events = stride_events(rollout, foot, skip)
    times = np.diff(rollout.t[events])
    return float(np.std(times) / np.mean(times)) if len(times) > 2 else float("nan")


# -- Rosenstein's local divergence exponent --------------------------------------------------
def divergence_exponent(signal, dt: float, period: float, dim: int = 5,
                        delay: int | None = None, horizon: float = 0.5) -> float:
    """Rosenstein's largest local (short-term) divergence exponent, in 1/stride.

    Delay-embeds the (N,) or (N, c) `signal` (`dim` delays of `delay` samples, default a
    quarter period), pairs each point with its nearest neighbour more than a period away in
    time, and fits the slope of the mean log distance over the first `horizon` strides.
    """
    x = np.asarray(signal, float)
    x = x[:, None] if x.ndim == 1 else x
    x = (x - x.mean(axis=0)) / np.where(x.std(axis=0) > 0, x.std(axis=0), 1.0)
    steps = int(round(period / dt))
    delay = delay or max(1, steps // 4)
    m = len(x) - (dim - 1) * delay
    h = max(2, int(round(horizon * steps)))
    if steps < 4 or m < 4 * steps + h:
        need = (4 * steps + h) / steps + dim
        raise TooFewStrides(f"the signal covers {len(x) * dt / period:.1f} strides; the "
                            f"divergence exponent needs at least ~{need:.0f}")
    E = np.concatenate([x[i * delay:i * delay + m] for i in range(dim)], axis=1)
    n = m - h
    sq = np.sum(E[:n] ** 2, axis=1)
    d = sq[:, None] + sq[None, :] - 2 * E[:n] @ E[:n].T  # squared distances, (n, n)
    near = np.abs(np.arange(n)[:, None] - np.arange(n)[None, :]) <= steps
    d[near] = np.inf  # neighbours must be at least a stride apart in time
    nn = np.argmin(d, axis=1)
    ok = np.isfinite(d[np.arange(n), nn])
    i, j = np.arange(n)[ok], nn[ok]
    logs = [np.mean(np.log(np.linalg.norm(E[i + k] - E[j + k], axis=1) + 1e-12))
            for k in range(h)]
    slope = np.polyfit(np.arange(h) * dt / period, logs, 1)[0]
    return float(slope)


def stride_stability(rollout, phases=(0.0, 0.25, 0.5, 0.75),
                     skip: float = START_FROM_REST) -> dict:
    """All of the above for one rollout: multipliers at each phase of the left stride, the
    stride-time CV, the divergence exponent of the state features; NaN where too short."""
    out = {"strides": int(max(0, len(stride_events(rollout, 0, skip)) - 1)),
           "stride_time_cv": stride_time_cv(rollout, 0, skip), "phases": {}}
    for phase in phases:
        try:
            out["phases"][f"{phase:.2f}"] = floquet_from_strides(
                section_states(rollout, phase, 0, skip)).to_dict()
        except TooFewStrides as e:
            out["phases"][f"{phase:.2f}"] = {"error": str(e)}
    events = stride_events(rollout, 0, skip)
    try:
        period = float(np.mean(np.diff(rollout.t[events])))
        lo, hi = events[0], events[-1]
        out["divergence_exponent"] = divergence_exponent(
            state_features(rollout)[lo:hi, :8], rollout.dt, period)
    except (TooFewStrides, IndexError, ValueError) as e:
        out["divergence_exponent"] = float("nan")
        out["divergence_error"] = str(e)
    values = [p["max_multiplier"] for p in out["phases"].values() if "max_multiplier" in p]
    out["max_multiplier"] = max(values) if values else float("nan")
    return out

