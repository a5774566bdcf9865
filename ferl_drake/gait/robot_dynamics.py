"""Gait analysis of another robot's policy: its recorded loop, return map, orbits and chaos.

The Ranger Max analysis (gait/dynamics.py) for any spec robot (ferl_drake.robot): the
closed loop is ``build_robot_diagram(spec, case, feedback=policy)``, stepped by the one
simulator (the unit base quaternion); the section is the feedforward entering its first state
(a control tick), its coordinates the base's roll, pitch, yaw and height and every other
position and velocity of the plant (the base's x and y are neutral on flat ground and left
out), so the map is the whole loop: ``RobotReturnMap`` from recorded section k gives recorded
section k + 1. The orbit search, the Lyapunov exponent and the stride-to-stride estimate are
gait/orbits.py's and gait/stride.py's, unchanged; the gait class comes from the footfalls of
any number of feet (gait/footfalls.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ferl_drake.gait.dynamics import (
    ANALYZE_ORBIT_EVALUATIONS,
    NEWTON_STEPS,
    ORBIT_EVALUATIONS,
    ORBIT_TOL,
    gait_verdict,
    lyapunov_summary,
    orbit_summary,
)
from ferl_drake.gait.limit_cycle import _quat_to_rpy, _rpy_to_quat, section_indices, tick_runs
from ferl_drake.gait.return_map import NoCrossing, ReturnMap

START_FROM_REST = 2.5  # s left out of stride statistics (gait/stride.py's)


@dataclasses.dataclass
class RobotRollout:
    """One closed-loop run sampled every control tick (sample 0 at t = 0)."""

    t: np.ndarray  # (N,)
    k_p: np.ndarray  # (N,) feedforward state
    t_step: np.ndarray  # (N,) the period the feedforward holds
    q: np.ndarray  # (N, nq) plant positions
    v: np.ndarray  # (N, nv)
    contact: np.ndarray  # (N, F) feet in contact, spec order
    vx: np.ndarray  # (N,) base forward speed (world)
    fell: bool
    fell_at: float
    start_height: float
    body: np.ndarray | None = None  # (N,) a body other than the feet on the ground


def closed_loop(policy):
    """The spec robot's diagram with the policy inside (a RobotDiagram)."""
    from ferl_drake.control.policy import PolicyFile, PolicyFileError
    from ferl_drake.robot_diagram import build_robot_diagram

    pf = policy if isinstance(policy, PolicyFile) else PolicyFile.load(policy)
    spec = pf.robot_spec
    if spec is None:
        raise PolicyFileError("this policy was trained on Ranger Max: analyse it with "
                              "ferl analyze (gait/dynamics.py)")
    return build_robot_diagram(spec, pf.case, plant_options=pf.plant_options, feedback=pf)


def record_robot(rd, seconds: float, seed: int = 0, init_noise: float = 0.01) -> RobotRollout:
    """`seconds` of the closed loop `rd` from the spec's stance (joint angles uniformly
    perturbed by `init_noise` rad, seeded), to a fall or the end."""
    from ferl_drake.contacts import FootContacts

    plant, spec, layout = rd.plant, rd.spec, rd.layout
    context = rd.diagram.CreateDefaultContext()
    pc = plant.GetMyMutableContextFromRoot(context)
    q0 = rd.start_positions()
    rng = np.random.default_rng(seed)
    q0[layout.q_joints] += rng.uniform(-init_noise, init_noise, len(spec.joints))
    plant.SetPositions(pc, q0)
    rd.reset_feedforward(context)
    ff = rd.feedforward.GetMyContextFromRoot(context)
    contacts = FootContacts(plant, spec.feet)
    sim = rd.simulator(context)
    sim.Initialize()
    z0 = float(q0[layout.q_base + 6])
    rows = {k: [] for k in ("t", "k_p", "t_step", "q", "v", "contact", "vx", "body")}
    fell, fell_at = False, float("nan")
    for tick in range(int(round(seconds / 0.01)) + 1):
        if tick:
            sim.AdvanceTo(tick * 0.01)
        q, v = plant.GetPositions(pc), plant.GetVelocities(pc)
        k, _, held = ff.get_discrete_state_vector().value()
        feet, body = contacts.feet_and_body(pc)
        for key, val in (("t", tick * 0.01), ("k_p", int(k)), ("t_step", held), ("q", q),
                         ("v", v), ("contact", feet), ("vx", v[layout.v_base + 3]),
                         ("body", body)):
            rows[key].append(val)
        if rd.fall(pc, z0, q[layout.q_base + 6]):
            fell, fell_at = True, tick * 0.01
            break
    arr = {k: np.array(v) for k, v in rows.items()}
    return RobotRollout(arr["t"], arr["k_p"], arr["t_step"], arr["q"], arr["v"],
                        arr["contact"].astype(bool), arr["vx"], fell, fell_at, z0,
                        arr["body"].astype(bool))


class RobotReturnMap:
    """The stride map of a spec robot's closed loop (see the module doc). Coordinates: base
    roll, pitch, yaw, height, the other positions, all velocities. ``last_piece``: the
    stride's tick counts per feedforward state (the map is smooth inside one piece)."""

    def __init__(self, rd, max_time: float = 4.0, crossing: int = 1,
                 max_seconds: float | None = None):
        self.rd = rd
        plant, b = rd.plant, rd.layout.q_base
        self._others = np.array([i for i in range(plant.num_positions())
                                 if not b <= i < b + 7])
        self.start_height = None
        self._height0 = float("nan")
        self._ticks: list[int] = []
        self.last_piece = None
        self._ff = rd.feedforward
        self.map = ReturnMap(rd.diagram, self._guard, self._embed, self._project,
                             step=0.01, max_time=max_time, max_seconds=max_seconds,
                             abort=self._fell, crossing=crossing, simulator=rd.simulator)

    @property
    def size(self) -> int:
        return 4 + len(self._others) + self.rd.plant.num_velocities()

    def to_state(self, x):
        b = self.rd.layout.q_base
        q = np.zeros(self.rd.plant.num_positions())
        q[b:b + 4] = _rpy_to_quat(*x[:3])
        q[b + 6] = x[3]
        n = len(self._others)
        q[self._others] = x[4:4 + n]
        return q, np.asarray(x[4 + n:], float)

    def from_state(self, q, v):
        b = self.rd.layout.q_base
        return np.r_[_quat_to_rpy(q[b:b + 4]), q[b + 6], q[self._others], v]

    def _guard(self, context):
        k = int(self._ff.GetMyContextFromRoot(context).get_discrete_state_vector().value()[0])
        self._ticks.append(k)
        return 1.0 if k == 0 else -1.0

    def _embed(self, x, context):
        q, v = self.to_state(x)
        pc = self.rd.plant.GetMyMutableContextFromRoot(context)
        self.rd.plant.SetPositions(pc, q)
        self.rd.plant.SetVelocities(pc, v)
        # (k, t_p) = (0, 0); the held period is not read before the section's own tick
        # overwrites it (a lift's target at t_p = 0 does not depend on it)
        self.rd.reset_feedforward(context)
        self._height0 = x[3] if self.start_height is None else self.start_height
        self._ticks = []

    def _project(self, context):
        pc = self.rd.plant.GetMyContextFromRoot(context)
        return self.from_state(self.rd.plant.GetPositions(pc), self.rd.plant.GetVelocities(pc))

    def _fell(self, context):
        why = self.rd.fall(self.rd.plant.GetMyContextFromRoot(context), self._height0)
        if why:
            return f"the robot fell {context.get_time():.2f} s after the section ({why})"
        return None

    def __call__(self, x):
        self.last_piece = None
        out = self.map(x)
        self.last_piece = tick_runs(self._ticks)
        return out

    def section_states_from_record(self, rollout: RobotRollout, after: float = 2.0):
        """Section coordinates at every entry into the first state after `after` s (and
        before a fall); (states (m, size), their sample indices)."""
        self.start_height = rollout.start_height
        enter = section_indices(rollout.k_p)
        enter = enter[rollout.t[enter] >= after]
        if rollout.fell:
            enter = enter[rollout.t[enter] < rollout.fell_at]
        if not len(enter):
            raise NoCrossing(f"the rollout never entered the first state after {after} s")
        return np.array([self.from_state(rollout.q[i], rollout.v[i]) for i in enter]), enter


def robot_gait_dynamics(policy, seconds: float = 60.0, *, seed: int = 0,
                        ks=(1, 2, 3, 4), orbit_evaluations: int = ORBIT_EVALUATIONS,
                        newton_steps: int = NEWTON_STEPS,
                        after: float = START_FROM_REST) -> dict:
    """A spec robot's gait as a dynamical system (gait/dynamics.py's questions): the gait
    class and footfall pattern, stride-time CV, periodic orbits of period ks (or each
    period's residual floor), the largest Lyapunov exponent with its interval, the
    stride-to-stride estimate, and a verdict; JSON-ready values."""
    rd = closed_loop(policy)
    return dynamics_of(rd, record_robot(rd, seconds, seed), ks=ks,
                       orbit_evaluations=orbit_evaluations,
                       newton_steps=newton_steps, after=after)


def dynamics_of(rd, r: RobotRollout, *, ks=(1, 2, 3, 4),
                orbit_evaluations: int = ORBIT_EVALUATIONS, newton_steps: int = NEWTON_STEPS,
                after: float = START_FROM_REST) -> dict:
    """robot_gait_dynamics of a recorded rollout `r` of the closed loop `rd`."""
    from ferl_drake.evaluation.robot import episode_gait
    from ferl_drake.gait.footfalls import footfall_pattern
    from ferl_drake.gait.orbits import search_orbits
    from ferl_drake.gait.stride import TooFewStrides, floquet_from_strides

    k0 = int(round(after / 0.01))
    out = {"robot": rd.spec.name, "case": rd.case.name,
           "rollout_seconds": float(r.fell_at if r.fell else r.t[-1]), "fell": r.fell,
           "gait": episode_gait(r.contact, r.vx, r.fell, body=r.body),
           "mean_vx": float(r.vx[k0:].mean()) if len(r.vx) > k0 else None}
    try:
        p = footfall_pattern(r.contact[k0:], 0.01)
        out["footfalls"] = {"duty": p.duty.tolist(), "phase": p.phase.tolist(),
                            "period_s": p.period, "strides": p.strides}
    except ValueError as e:
        out["footfalls"] = {"error": str(e)}
    P = RobotReturnMap(rd)
    try:
        states, enter = P.section_states_from_record(r, after=after)
    except NoCrossing as e:
        return {**out, "sections": 0, "verdict": "no sections", "reason": str(e)}
    times = np.diff(r.t[enter])
    out["sections"] = int(len(states))
    out["stride_time_cv"] = float(times.std() / times.mean()) if len(times) > 2 else None
    orbits = search_orbits(P, states, ks, newton_steps=newton_steps, tol=ORBIT_TOL,
                           max_evaluations=orbit_evaluations)
    out["orbits"] = [o.to_dict() for o in orbits]
    out["orbit"] = orbit_summary(orbits)
    out["residual_floor"] = {str(o.k): o.residual for o in orbits}
    out["lyapunov"] = lyapunov_summary(P, states)
    try:
        f = floquet_from_strides(states)
        out["stride_estimate"] = {"max_multiplier": f.max_multiplier,
                                  "interval": list(f.interval), "baseline": f.baseline}
    except (TooFewStrides, ValueError) as e:
        out["stride_estimate"] = {"error": str(e)}
    out["verdict"] = gait_verdict(out)
    return out


ZOOM = 1.5  # s of the gait diagram's zoom: a few strides, each touchdown readable
START_SECONDS = 3.0  # s of the gait diagram's start from rest


def plot_footfalls(r: RobotRollout, feet, path, title: str = "", zoom: float = ZOOM) -> None:
    """Hildebrand's gait diagram: each foot's stance as bars over time, the start from rest
    (the first START_SECONDS) above and the last `zoom` seconds below; the dashed lines are the
    feedforward's cycle starts (its return to its first state): a gait that follows the state
    machine repeats between two of them, one that lands once per state repeats twice."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ferl_drake.figures import save_figure

    height = 0.45 * len(feet)
    fig, axes = plt.subplots(2, 1, figsize=(8, 1.3 + 2 * height),
                             gridspec_kw={"height_ratios": [1, 1]})
    t_end = float(r.t[-1])
    windows = [(float(r.t[0]), min(t_end, START_SECONDS)),
               (max(float(r.t[0]), t_end - zoom), t_end)]
    starts = r.t[section_indices(r.k_p)]
    for ax, (a_t, b_t) in zip(axes, windows):
        for row in range(len(feet)):
            c = r.contact[:, row].astype(int)
            edges = np.flatnonzero(np.diff(np.r_[0, c, 0]))
            ax.broken_barh([(r.t[min(a, len(r.t) - 1)], (b - a) * 0.01)
                            for a, b in zip(edges[::2], edges[1::2])], (row + 0.1, 0.8),
                           color=f"C{row}")
        for t in starts[(starts >= a_t) & (starts <= b_t)]:
            ax.axvline(t, color="k", lw=0.8, ls="--")
        ax.set_yticks(np.arange(len(feet)) + 0.5, list(feet))
        ax.invert_yaxis()
        ax.set_xlim(a_t, b_t)
    axes[0].set_title(f"{title or 'foot contact (gait diagram)'}: the start from rest",
                      fontsize=9)
    axes[1].set_title(f"the last {windows[1][1] - windows[1][0]:.1f} s of "
                      f"{t_end:.0f} s; dashed: the feedforward's cycle starts", fontsize=8)
    axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    save_figure(fig, path)


def analyze_robot(policy, out, seconds: float = 30.0, limit_cycle: bool = True,
                  ks=(1, 2, 3, 4), orbit_evaluations: int = ANALYZE_ORBIT_EVALUATIONS) -> dict:
    """`ferl analyze` for a spec robot's policy: writes analysis.json (robot_gait_dynamics's
    figures; the orbit search of periods `ks` and the exponent unless `limit_cycle` is False)
    and gait_diagram.png (the footfalls of the recorded run) into `out`."""
    from pathlib import Path

    from ferl_drake import atomic

    out = Path(out)
    rd = closed_loop(policy)
    r = record_robot(rd, seconds)
    result = dynamics_of(rd, r, ks=ks, orbit_evaluations=orbit_evaluations) if limit_cycle else None
    if result is None:
        from ferl_drake.evaluation.robot import episode_gait

        result = {"robot": rd.spec.name, "case": rd.case.name, "fell": r.fell,
                  "gait": episode_gait(r.contact, r.vx, r.fell, body=r.body),
                  "verdict": "not computed",
                  "mean_vx": float(r.vx.mean())}
    out.mkdir(parents=True, exist_ok=True)
    atomic.write_json(out / "analysis.json", result, strict=True)
    plot_footfalls(r, rd.spec.feet, out / "gait_diagram.png",
                   f"{rd.spec.name} {rd.case.name}: {result['gait']}")
    return result
