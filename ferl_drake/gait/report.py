"""`ferl analyze`: a policy's rollout, gait class, limit cycle, pushes, figures and report.html."""

from __future__ import annotations

import csv
import html
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ferl_drake.diagram import build_diagram
from ferl_drake.figures import save_figure
from ferl_drake.gait.dynamics import (
    ANALYZE_ORBIT_EVALUATIONS,
    NEWTON_STEPS,
    ORBIT_TOL,
    gait_dynamics,
)
from ferl_drake.gait.limit_cycle import (
    FerlReturnMap,
    LimitCycle,
    NoCrossing,
    find_limit_cycle,
)
from ferl_drake.gait.metrics import rollout_metrics
from ferl_drake.gait.record import Rollout, record, replay_meshcat, write_replay
from ferl_drake.gait.stride import stride_stability

FIGURES = ("gait.gif", "velocity.png", "filmstrip.png", "t_step_histogram.png",
           "gait_diagram.png", "floquet.png")


def plot_velocity(r: Rollout, path: Path, title: str):
    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.plot(r.t, r.vx, lw=1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("forward velocity (m/s)")
    ax.set_title(title)
    if r.fell:
        ax.axvline(r.fell_at, color="tab:red", lw=1, label="fell")
        ax.legend()
    fig.tight_layout()
    save_figure(fig, path)


def stance_label(contact) -> str:
    return {(True, True): "double", (True, False): "left", (False, True): "right",
            (False, False): "flight"}[tuple(bool(c) for c in contact)]


def write_animation(r: Rollout, path: Path, seconds: float = 3.0, fps: int = 12,
                    width: int = 288, height: int = 216, t0: float | None = None) -> Path:
    """An animated GIF of the gait (RenderEngineVtk frames, Pillow's GIF writer), the camera
    following the torso from the side; `seconds` of the rollout from `t0` (default: up to 2 s
    in, or the last seconds before a fall)."""
    from PIL import Image

    from ferl_drake import atomic
    from ferl_drake.gait.render import Renderer
    from ferl_drake.model import StateLayout

    renderer = Renderer(width=width, height=height, fov_y=np.pi / 4.2)
    layout = StateLayout.of(renderer.plant)
    end = r.fell_at if r.fell else r.t[-1]
    if t0 is None:
        t0 = max(0.0, min(end - seconds, 2.0))
    frames = []
    for t in np.arange(t0, min(t0 + seconds, end), 1.0 / fps):
        i = int(np.argmin(np.abs(r.t - t)))
        q = np.zeros(renderer.plant.num_positions())
        q[:7] = r.base_pose[i]
        q[layout.q_joints] = r.joint_angles[i]
        x, y = q[4], q[5]
        img = renderer.render(q, eye=[x + 0.1, y - 3.4, 1.3], target=[x + 0.1, y, 0.75])
        frames.append(Image.fromarray(img).quantize(colors=64, method=Image.Quantize.MEDIANCUT))
    if not frames:
        raise ValueError("the rollout is too short to animate")
    with atomic.atomic_path(path) as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                       duration=int(1000 / fps), loop=0, optimize=True)
    return Path(path)


def plot_filmstrip(r: Rollout, path: Path, frames: int = 8, t0: float | None = None,
                   span: float = 1.2):
    """Snapshots over one `span` of the rollout, the stance foot named under each frame."""
    from ferl_drake.gait.render import Renderer
    from ferl_drake.model import JOINT_NAMES  # noqa: F401

    renderer = Renderer(width=240, height=320)
    plant = renderer.plant
    if t0 is None:
        end = r.fell_at if r.fell else r.t[-1]
        t0 = max(0.0, min(end - span, 2.0))
    times = np.linspace(t0, min(t0 + span, r.t[-1]), frames)
    fig, axes = plt.subplots(1, frames, figsize=(1.9 * frames, 3.3))
    from ferl_drake.model import StateLayout

    layout = StateLayout.of(plant)
    for ax, t in zip(np.atleast_1d(axes), times):
        i = int(np.argmin(np.abs(r.t - t)))
        q = np.zeros(plant.num_positions())
        q[:7] = r.base_pose[i]
        q[layout.q_joints] = r.joint_angles[i]
        x, y = q[4], q[5]
        img = renderer.render(q, eye=[x, y - 3.2, 1.7], target=[x, y, 0.7])
        ax.imshow(img)
        ax.set_title(f"{r.t[i]:.2f} s", fontsize=8)
        label = stance_label(r.contact[i])
        ax.set_xlabel(f"stance: {label}", fontsize=8,
                      color={"left": "tab:red", "right": "tab:green"}.get(label, "k"))
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle("gait sequence (red = left leg, green = right)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)


def plot_t_step_histogram(r: Rollout, path: Path, case: str = "ferl_varied"):
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.hist(r.t_step * 1000, bins=np.arange(150, 660, 20), color="tab:purple")
    ax.set_xlabel("T_step (ms)")
    ax.set_ylabel("control steps")
    ax.set_title({"rl": "rl: no feedforward, T_step only paces the phase clock",
                  "ferl_fixed": "T_step histogram (fixed period)"}.get(
        case, "T_step histogram (paper Fig. 14)"), fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def plot_gait_diagram(r: Rollout, path: Path):
    fig, ax = plt.subplots(figsize=(8, 2.0))
    for row, (name, color) in enumerate((("left", "tab:red"), ("right", "tab:green"))):
        c = r.contact[:, row].astype(int)
        edges = np.flatnonzero(np.diff(np.r_[0, c, 0]))
        for a, b in zip(edges[::2], edges[1::2]):
            ax.broken_barh([(r.t[min(a, len(r.t) - 1)], (b - a) * r.dt)], (row + 0.1, 0.8),
                           color=color)
    ax.set_yticks([0.5, 1.5], ["left", "right"])
    ax.set_xlabel("time (s)")
    ax.set_title("foot contact (gait diagram)")
    ax.set_xlim(r.t[0], r.t[-1])
    fig.tight_layout()
    save_figure(fig, path)


def plot_floquet(lc: LimitCycle, path: Path):
    fig, ax = plt.subplots(figsize=(4, 4))
    th = np.linspace(0, 2 * np.pi, 200)
    ax.plot(np.cos(th), np.sin(th), "k", lw=1)
    if lc.found:
        m = lc.multipliers
        ax.plot(m.real, m.imag, "o", color="tab:blue")
        ax.set_title(f"Floquet multipliers (max |λ| = {lc.max_multiplier:.2f})", fontsize=9)
    else:
        ax.text(0, 0, "no limit cycle found:\n" + lc.reason, ha="center", va="center",
                fontsize=7, wrap=True)
        ax.set_title("Floquet multipliers", fontsize=9)
    ax.set_aspect("equal")
    ax.set_xlim(-1.3, 1.3)
    ax.set_ylim(-1.3, 1.3)
    fig.tight_layout()
    save_figure(fig, path)


def plot_reward_curves(runs: dict, path: Path):
    """runs: label -> a run folder or its curves.csv; the paper's Fig. 4."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for label, run in runs.items():
        x, y = read_curve(Path(run) / "curves.csv" if Path(run).is_dir() else Path(run))
        ax.plot(x / 1e6, y, label=label)
    ax.set_xlabel("training steps (millions)")
    ax.set_ylabel("mean episode return")
    ax.set_title("cumulative reward (paper Fig. 4)")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path)


def read_curve(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(timesteps, mean episode return) of a curves.csv."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return (np.array([int(r["timesteps"]) for r in rows], float),
            np.array([float(r["ep_rew_mean"]) for r in rows]))


def plot_reward_bands(groups: dict, path: Path, steps: float = 8e6):
    """groups: label -> list of curves.csv (one per seed). The paper's Fig. 4 over seeds: the
    mean return across seeds with the band from the lowest to the highest seed, on a common
    grid up to the shortest run; thin lines: each seed."""
    fig, ax = plt.subplots(figsize=(7.5, 3.8))
    for i, (label, files) in enumerate(groups.items()):
        curves = [read_curve(p) for p in files]
        end = min(min(c[0][-1] for c in curves), steps)
        grid = np.linspace(0, end, 200)
        ys = np.array([np.interp(grid, x, y) for x, y in curves])
        color = f"C{i}"
        for x, y in curves:
            ax.plot(x / 1e6, y, color=color, lw=0.5, alpha=0.5)
        ax.plot(grid / 1e6, ys.mean(0), color=color, lw=1.8,
                label=f"{label} ({len(files)} seed{'s' if len(files) > 1 else ''})")
        if len(files) > 1:
            ax.fill_between(grid / 1e6, ys.min(0), ys.max(0), color=color, alpha=0.2)
    ax.set_xlabel("training steps (millions)")
    ax.set_ylabel("mean episode return")
    ax.set_title("cumulative reward over seeds (paper Fig. 4): mean, band = lowest to highest "
                 "seed", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def plot_case_velocities(cases: dict, path: Path):
    """cases: panel title -> {label: (Rollout, paper speed or None)}; one panel per case with the
    forward velocity of its policies over time, like the paper's Figs. 5, 8 and 11."""
    if not cases:
        raise ValueError("plot_case_velocities needs at least one case")
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 3.2), sharey=True,
                             squeeze=False)
    for ax, (title, runs) in zip(axes[0], cases.items()):
        for i, (label, (r, paper_v)) in enumerate(runs.items()):
            color = f"C{i}"
            ax.plot(r.t, r.vx, lw=0.8, color=color, label=label)
            if paper_v is not None:
                ax.axhline(paper_v, color=color, ls="--", lw=0.8)
            if r.fell:
                ax.axvline(r.fell_at, color=color, ls=":", lw=1)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("time (s)")
        ax.legend(fontsize=8, loc="lower right")
    axes[0][0].set_ylabel("forward velocity (m/s)")
    fig.suptitle("forward velocity in the diagram (dashed: the paper's speed; dotted: a fall)",
                 fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)


def limit_cycle_of(fd, r: Rollout, iterations: int = 8) -> LimitCycle:
    P = FerlReturnMap(fd)
    try:
        x0, t_step = P.section_state_from_record(r, after=min(2.0, r.t[-1] / 4))
    except NoCrossing as e:
        return LimitCycle(False, f"no section crossing: {e}")
    P.t_step = t_step
    return find_limit_cycle(P, x0, iterations=iterations, newton_steps=3,
                            fd_steps=(1e-3, 1e-4), fd_step=1e-3)


def periodic_orbits_of(fd, r: Rollout, ks=(1, 2, 3, 4),
                       max_evaluations: int = ANALYZE_ORBIT_EVALUATIONS) -> list:
    """Period-1..4 orbits of the closed loop by multiple shooting from the recorded section
    states (ferl_drake/gait/orbits.py); each search has a budget of map evaluations."""
    from ferl_drake.gait.orbits import PeriodicOrbit, search_orbits

    P = FerlReturnMap(fd)
    try:
        states, t_steps = P.section_states_from_record(r, after=min(2.0, r.t[-1] / 4))
    except NoCrossing as e:
        return [PeriodicOrbit(k, False, f"no section crossing: {e}", float("nan"),
                              float("nan")) for k in ks]
    P.t_step = float(np.median(t_steps))
    return search_orbits(P, states, ks, newton_steps=NEWTON_STEPS, tol=ORBIT_TOL,
                         max_evaluations=max_evaluations)


def analyze(policy, out, *, case: str | None = None, seconds: float = 10.0, run=None,
            push: bool = True, limit_cycle: bool = True, replay: bool = True) -> dict:
    """Everything about one closed loop; writes figures, rollout.npz, metrics.json and
    report.html into `out`. `policy`: a policy file / PolicyFile, or (case required) any
    feedback system."""
    from ferl_drake.control.policy import PolicyFile

    out = Path(out)
    name = str(policy)
    if isinstance(policy, (str, Path)):
        policy = PolicyFile.load(policy)  # checked before anything is written
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be a positive number, got {seconds!r}")
    if isinstance(policy, PolicyFile) and policy.robot:  # another robot: its analysis
        from ferl_drake.gait.robot_dynamics import analyze_robot

        return analyze_robot(policy, out, seconds, limit_cycle=limit_cycle)
    out.mkdir(parents=True, exist_ok=True)
    if isinstance(policy, PolicyFile):
        case = case or policy.default_case
    if case is None:
        raise ValueError("case is required when the feedback is a system")
    meshcat = replay_meshcat() if replay else None
    fd = build_diagram(case, feedback=policy, meshcat=meshcat)
    r = record(fd, seconds=seconds)
    r.save(out / "rollout.npz")
    if meshcat is not None:
        write_replay(meshcat, out / "replay.html", follow=r)
    metrics = rollout_metrics(r)
    title = f"{case}: {Path(name).name}"
    plot_velocity(r, out / "velocity.png", title)
    plot_filmstrip(r, out / "filmstrip.png")
    write_animation(r, out / "gait.gif")
    plot_t_step_histogram(r, out / "t_step_histogram.png", case)
    plot_gait_diagram(r, out / "gait_diagram.png")
    fd_lc = build_diagram(case, feedback=policy)
    lc = limit_cycle_of(fd_lc, r) if limit_cycle else LimitCycle(False, "not computed")
    plot_floquet(lc, out / "floquet.png")
    if limit_cycle:  # orbits k = 1..4, Lyapunov exponent, stride estimate (gait/dynamics.py)
        dynamics = gait_dynamics(fd_lc, r, ks=(1, 2, 3, 4),
                                 orbit_evaluations=ANALYZE_ORBIT_EVALUATIONS,
                                 after=min(2.5, r.t[-1] / 4))
    else:
        dynamics = {"verdict": "not computed"}
    pushes = []
    if push:
        from ferl_drake.gait.push import push_table

        pushes = [p.__dict__ for p in push_table(fd_lc, directions=("forward", "left"),
                                                 phases=(0, 2), hold=5.0, iterations=5)]
    if run is not None:
        plot_reward_curves({case: run}, out / "reward_curves.png")
    summary = {
        "policy": name, "case": case, "seconds": seconds, "fell_at": r.fell_at if r.fell
        else None, "gait": metrics.to_dict(),
        "limit_cycle": {"found": lc.found, "reason": lc.reason, "reliable": lc.reliable,
                        "unsure": lc.unsure,
                        "max_multiplier": lc.max_multiplier if lc.found else None,
                        "multipliers_abs": sorted(np.abs(lc.multipliers).tolist(),
                                                  reverse=True)[:6] if lc.found else None,
                        "periodicity_error": lc.periodicity_error, "period_s": lc.period},
        # Multiple shooting from the recorded strides: an exact periodic orbit or its residual;
        # the Lyapunov exponent and the verdict (the fields of docs/gait.md's table).
        "periodic_orbits": dynamics.get("orbits", []),
        "gait_dynamics": {k: v for k, v in dynamics.items() if k != "orbits"},
        "pushes": pushes,
        # Data-driven stability of the recorded strides (gait/stride.py): a number for
        # gaits whose return map has no fixed point; needs ≥ 20 strides (--seconds 30+).
        "stride_stability": stride_stability(r, phases=(0.0, 0.5)),
        "humanlike": _humanlike(r, metrics.gait_before_fall),
    }
    from ferl_drake import atomic

    atomic.write_json(out / "metrics.json", summary, strict=True)
    write_report(out, summary, run is not None, replay)
    return summary


def _humanlike(r: Rollout, gait: str) -> dict:
    """Humanlike markers against the human range of the gait, and the paper's statements."""
    from ferl_drake.gait.human import humanlike_markers, judge, paper_statements

    m = humanlike_markers(r)
    if "error" in m:
        return {"error": m["error"]}
    return {"markers": {k: v for k, v in m.items()}, "against_human": judge(m, gait),
            "paper_statements": paper_statements(m)}


def _fmt(v):
    if isinstance(v, float):
        return "n/a" if not math.isfinite(v) else f"{v:.3g}"
    if isinstance(v, (tuple, list)):
        return ", ".join(_fmt(x) for x in v)
    return html.escape(str(v))


def write_report(out: Path, s: dict, reward_curves: bool, replay: bool):
    from ferl_drake import atomic

    g = s["gait"]
    rows = "".join(f"<tr><td>{html.escape(k)}</td><td>{_fmt(v)}</td></tr>" for k, v in g.items())
    lc = s["limit_cycle"]
    pushes = "".join(
        f"<tr><td>{p['direction']}</td><td>{p['phase']}</td><td>{p['max_impulse']:.1f}</td>"
        f"<td>{html.escape(p['reason'])}</td></tr>" for p in s["pushes"])
    orbits = "; ".join(f"period {o['k']}: {html.escape(o['reason'])}"
                       for o in s.get("periodic_orbits", [])) or "not computed"
    figs = list(FIGURES) + (["reward_curves.png"] if reward_curves else [])
    imgs = "".join(f'<figure><img src="{f}" alt="{f}"><figcaption>{f}</figcaption></figure>'
                   for f in figs)
    text = f"""<!doctype html><html><head><meta charset="utf-8">
<title>ferl analyze: {html.escape(s['policy'])}</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:auto}}img{{max-width:100%}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 8px}}</style>
</head><body>
<h1>{html.escape(s['case'])}: {html.escape(Path(s['policy']).name)}</h1>
<p>Gait: <b>{html.escape(g['gait'])}</b> — {html.escape(g['reason'])}.
Fell at: {s['fell_at'] if s['fell_at'] is not None else 'did not fall'}.</p>
<p>Limit cycle: {'found, max |Floquet multiplier| = ' + _fmt(lc['max_multiplier'])
                 if lc['found'] else 'no limit cycle found — ' + html.escape(lc['reason'])}.</p>
<p>Periodic orbits (multiple shooting from the recorded strides): {orbits}.</p>
<p>As a dynamical system: <b>{html.escape(s.get('gait_dynamics', {}).get('verdict', 'n/a'))}</b>
(largest Lyapunov exponent of the stride map:
{_fmt(s.get('gait_dynamics', {}).get('lyapunov', {}).get('per_second', float('nan')))} 1/s,
95 % CI {_fmt(s.get('gait_dynamics', {}).get('lyapunov', {}).get('interval', ()))}).</p>
{'<p><a href="replay.html">3D replay (Meshcat)</a></p>' if replay else ''}
<h2>Gait metrics</h2><table>{rows}</table>
<h2>Largest push survived (N·s, 0.1 s on the torso)</h2>
<table><tr><th>direction</th><th>phase k_p</th><th>impulse</th><th>note</th></tr>{pushes}
</table>
<h2>Figures</h2>{imgs}
</body></html>
"""
    atomic.write_text(out / "report.html", text)
