"""Study: why stance feet lift and re-land within a stance. Writes docs/stance_bounce.md.

A "bounce" is a touchdown of a foot that is not a step: the foot leaves the ground for more
than the 20 ms chatter gap and lands again while the feedforward has not lifted it (its
own lift state has not come round since it last landed). For every shipped 8 M policy, and for
the skipping ferl_varied 8 M policy under each changed setting (contact stiffness and
dissipation, the sole's spheres, the plant step, the PD gains, the contact approximation),
it measures bounces per stance, touchdowns per foot per stride and the flight fraction, over
deterministic episodes; then two counterfactuals that separate the policy from the physics:
a drop test of the feedforward-only robot (does the contact itself rebound?) and the
policy's stance-leg feedback held at its touchdown value (does the bounce go?).

    python analysis/stance_bounce.py            # ~15 min on one core
    python analysis/stance_bounce.py --quick    # 3 episodes a setting
    python analysis/stance_bounce.py --experiment models/policies/X_8M.pt ...
        # only these policy files, added to the experiments table (the rest kept)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import ferl_drake  # noqa: E402
from ferl_drake import atomic  # noqa: E402
from ferl_drake.control.feedforward import LEFT_LIFT, RIGHT_LIFT  # noqa: E402
from ferl_drake.control.observation import OBS  # noqa: E402
from ferl_drake.control.policy import PolicyFile  # noqa: E402
from ferl_drake.env import CONTROL_PERIOD  # noqa: E402
from ferl_drake.figures import write_doc_blocks  # noqa: E402
from ferl_drake.gait.metrics import debounce, gait_metrics, stance_bounces, touchdowns  # noqa: E402
from ferl_drake.model import FOOT_BODIES, MODEL_PATH, PlantOptions  # noqa: E402
from ferl_drake.resources import checkout_script, shipped_policy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "stance_bounce.md"
FIG = ROOT / "docs" / "figures" / "stance_bounce.png"
JSON = ROOT / "docs" / "figures" / "stance_bounce.json"
LIFT = (LEFT_LIFT, RIGHT_LIFT)
SEED = 20_000  # evaluation seeds, disjoint from training (0-15, >= 409,600) and ferl evaluate


def sdf_variant(changes: dict[str, float], base: Path = MODEL_PATH) -> Path:
    """The model version `base` (a shipped SDF) as the generator writes it with the soles'
    contact properties scaled (`stiffness`, `dissipation`) or their sphere radius set
    (`sole_radius`, m); the torso and knee spheres keep theirs (models/generate_ranger_max.py's
    ``variant``, not an edit of the file)."""
    gen = checkout_script("models/generate_ranger_max.py")
    unknown = set(changes) - {"stiffness", "dissipation", "sole_radius"}
    if unknown:
        raise ValueError(f"unknown sole changes {sorted(unknown)}")
    text = gen.variant(Path(base).stem, changes.get("stiffness", 1.0),
                       changes.get("dissipation", 1.0), changes.get("sole_radius"))
    path = Path(tempfile.mkdtemp(prefix="ferl_bounce_")) / "ranger_max.sdf"
    path.write_text(text)
    return path


@dataclasses.dataclass
class Census:
    episodes: int
    falls: int
    bounces_per_stance: float  # touchdowns within a stance beyond the first, per stance
    touchdowns_per_stride: float  # per foot (1: walk/run, 2: step-hop)
    flight: float  # fraction of time with neither foot down
    speed: float  # m/s, mean forward velocity
    gait: dict  # class -> share of episodes
    bounce_gap_ms: float  # median time a bouncing foot is up
    bounce_clearance_mm: float  # median peak rise of its ankle over where it lands again
    bounce_in_flight: float  # share of the bounce's air time with the other foot up too
    landing_depth_mm: float  # median deepest sole penetration in the step a foot lands
    stance_depth_mm: float  # median deepest sole penetration of a foot in contact


def sole_depths(plant, plant_context, port, feet) -> list[float]:
    """Deepest penetration (m) of each foot's spheres into the ground at the last step."""
    results = port.Eval(plant_context)
    out = [0.0, 0.0]
    for i in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(i)
        bodies = (int(info.bodyA_index()), int(info.bodyB_index()))
        for k, foot in enumerate(feet):
            if foot in bodies and int(plant.world_body().index()) in bodies:
                out[k] = max(out[k], info.point_pair().depth)
    return out


def census(policy: PolicyFile, episodes: int, seconds: float = 10.0, *,
           plant_options: PlantOptions = PlantOptions(), model_path: Path | None = None,
           hold_stance_feedback: bool = False, trace: bool = False):
    """Deterministic episodes of `policy` in a changed plant; with `trace`, also the first
    episode's per-step contact forces, heights and states (the figure). `model_path` None:
    the robot model the policy was trained on."""
    env = gym.make(ferl_drake.ENV_ID, policy=policy, plant_options=plant_options,
                   model_path=model_path, max_episode_steps=int(round(seconds / CONTROL_PERIOD)),
                   contact_info=True).unwrapped
    plant = env.fd.plant
    feet = [plant.GetBodyByName(n) for n in FOOT_BODIES]
    foot_index = [int(f.index()) for f in feet]
    port = plant.get_contact_results_output_port()
    landing_depth, stance_depth = [], []
    bounces = stances = falls = 0
    tps, flights, speeds, gaits, first = [], [], [], {}, None
    gap_ms, clearance_mm, in_flight = [], [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=SEED + ep)
        rows = []
        held = [None, None]  # stance-leg feedback held since that foot's touchdown
        was_down = [True, True]
        while True:
            a = env.policy_action(obs)
            if hold_stance_feedback:
                k_p = int(round(obs[OBS["k_p"]]))
                for foot in (0, 1):
                    legs = slice(4 * foot, 4 * foot + 4)
                    if k_p == LIFT[foot]:
                        held[foot] = None
                    elif held[foot] is not None:
                        a[legs] = held[foot]
                    elif was_down[foot] and rows and rows[-1]["contact"][foot]:
                        held[foot] = a[legs].copy()
            obs, _, term, trunc, info = env.step(a)
            pc = env.plant_context
            contact = (info["left_contact"], info["right_contact"])
            was_down = list(contact)
            rows.append(dict(
                contact=contact, k_p=info["k_p"], vx=info["vx"],
                force=env.contacts.forces(pc).tolist(),
                foot=[plant.EvalBodyPoseInWorld(pc, f).translation().tolist() for f in feet],
                body_x=float(plant.GetPositions(pc)[4]), z=info["base_height"],
                depth=sole_depths(plant, pc, port, foot_index)))
            if term or trunc:
                falls += int(term)
                break
        contact = np.array([r["contact"] for r in rows], bool)
        k_p = np.array([r["k_p"] for r in rows])
        b, s = stance_bounces(contact, np.stack([k_p == lift for lift in LIFT], axis=1),
                              CONTROL_PERIOD)
        bounces, stances = bounces + len(b), stances + s
        depth = np.array([r["depth"] for r in rows])
        for foot, starts in enumerate(touchdowns(contact)):
            landing_depth += depth[starts, foot].tolist()
            stance_depth += depth[contact[:, foot], foot].tolist()
        ankle_z = np.array([[f[2] for f in r["foot"]] for r in rows])
        for foot, off, on in b:
            gap_ms.append(1000 * (on - off) * CONTROL_PERIOD)
            clearance_mm.append(1000 * (ankle_z[off:on, foot].max() - ankle_z[on, foot]))
            in_flight.append(float(np.mean(~contact[off:on, 1 - foot])))
        skip = min(50, max(0, len(rows) - 20))
        foot_x = np.array([[f[0] for f in r["foot"]] for r in rows])
        m = gait_metrics(contact[skip:], CONTROL_PERIOD,
                         np.array([r["vx"] for r in rows])[skip:], foot_x[skip:],
                         fell=bool(term), body_x=np.array([r["body_x"] for r in rows])[skip:])
        tps.append(m.touchdowns_per_stride)
        flights.append(m.flight)
        speeds.append(m.speed)
        gaits[m.gait_before_fall] = gaits.get(m.gait_before_fall, 0) + 1
        if trace and first is None:
            first = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    env.close()
    result = Census(episodes, falls, bounces / max(stances, 1), float(np.nanmean(tps)),
                    float(np.mean(flights)), float(np.mean(speeds)),
                    {g: c / episodes for g, c in sorted(gaits.items(), key=lambda x: -x[1])},
                    *(float(np.median(x)) if x else float("nan")
                      for x in (gap_ms, clearance_mm, in_flight)),
                    *(1000 * float(np.median(x)) if x else float("nan")
                      for x in (landing_depth, stance_depth)))
    return (result, first) if trace else result


def drop_test(plant_options: PlantOptions = PlantOptions(), model_path: Path = MODEL_PATH,
              height: float = 0.05, seconds: float = 1.5) -> dict:
    """The robot in its θ1 crouch holding still (zero action, ferl_fixed with the feedforward
    off would step: rl's feedforward is off) dropped from `height`: the number of times a foot
    leaves the ground after the first landing, and the torso's peak rebound."""
    env = gym.make(ferl_drake.ENV_ID, case="rl", plant_options=plant_options,
                   model_path=model_path, init_noise=0.0, contact_info=True).unwrapped
    env.reset(seed=0)
    pc = env.plant_context
    q = env.fd.plant.GetPositions(pc).copy()
    q[6] += height
    env.fd.plant.SetPositions(pc, q)
    contact, z = [], []
    for _ in range(int(round(seconds / CONTROL_PERIOD))):
        _, _, term, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
        contact.append((info["left_contact"], info["right_contact"]))
        z.append(info["base_height"])
    env.close()
    c = debounce(np.array(contact, bool), CONTROL_PERIOD)
    raw = np.array(contact, bool)
    lifts = sum(max(0, len(td) - 1) for td in touchdowns(raw))
    land = int(np.argmax(raw.any(axis=1)))
    z = np.array(z)
    low = land + int(np.argmin(z[land:]))
    return {"height": height, "lift_offs_after_landing": lifts,
            "debounced_lift_offs": sum(max(0, len(td) - 1) for td in touchdowns(c)),
            "rebound_mm": float(1000 * (z[low:].max() - z[low])), "fell": bool(term)}


SETTINGS = {  # name -> (PlantOptions changes, SDF changes of the soles)
    "nominal (lagged, 0.01 s, k 2e5, d 20, r 0.01)": ({}, {}),
    "plant step 0.005 s": ({"time_step": 0.005}, {}),
    "plant step 0.002 s": ({"time_step": 0.002}, {}),
    "sap": ({"discrete_contact_approximation": "sap"}, {}),
    "similar": ({"discrete_contact_approximation": "similar"}, {}),
    "sole stiffness ×0.1 (model v2)": ({}, {"stiffness": 0.1}),
    "sole stiffness ×10": ({}, {"stiffness": 10.0}),
    "sole dissipation ×0.1": ({}, {"dissipation": 0.1}),
    "sole dissipation ×5": ({}, {"dissipation": 5.0}),
    "sole spheres r 0.03": ({}, {"sole_radius": 0.03}),
    "PD kd ×2 (100)": ({"kd": 100.0}, {}),
    "PD kp ×2 (2000, kd 100)": ({"kp": 2000.0, "kd": 100.0}, {}),
}
STIFFNESS = (0.03, 0.1, 0.3, 1.0)  # sole stiffness scales of the v1 model (0.1: model v2)
POLICIES = ("rl_8M", "ferl_fixed_8M", "ferl_varied_2.4M", "ferl_varied_8M",
            "ferl_varied_s1_8M")
SUBJECT = "ferl_varied_8M"
# Policies trained on model v2, in their own model (none until they are shipped).
V2_POLICIES = tuple(p.stem for p in sorted((ROOT / "models" / "policies").glob("*_v2_*.pt")))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--quick", action="store_true", help="3 episodes a setting")
    ap.add_argument("--experiment", nargs="+", type=Path, metavar="POLICY",
                    help="census only these policy files into the experiments table")
    args = ap.parse_args(argv)
    n = 3 if args.quick else args.episodes
    if args.experiment:
        return experiments(args.experiment, n)
    t0 = time.perf_counter()
    out = {"episodes": n, "seconds": 10.0, "policies": {}, "settings": {}, "drop": {},
           "stiffness": {}, "hold_stance_feedback": {}, "v2_policies": {},
           # --experiment rows are kept: the whole study does not know their files
           "experiments": json.loads(JSON.read_text()).get("experiments", {})
           if JSON.is_file() else {}}
    traces = {}

    def run(section, key, policy, **kw):
        res, tr = census(policy, n, trace=True, **kw)
        out[section][key] = dataclasses.asdict(res)
        print(f"{section} {key}: {out[section][key]}", flush=True)
        return tr

    for name in POLICIES:  # each in the model it was trained on
        run("policies", name, PolicyFile.load(shipped_policy(name)))
    subject = PolicyFile.load(shipped_policy(SUBJECT))
    for name, (plant, sole) in SETTINGS.items():
        path = sdf_variant(sole, subject.model_path) if sole else subject.model_path
        traces[f"{SUBJECT}, {name}"] = run("settings", name, subject,
                                           plant_options=PlantOptions(**plant), model_path=path)
        out["drop"][name] = drop_test(PlantOptions(**plant), path)
        print(f"drop {name}: {out['drop'][name]}", flush=True)
    for name in POLICIES[1:]:
        pf = PolicyFile.load(shipped_policy(name))
        for k in STIFFNESS:
            run("stiffness", f"{name} ×{k}", pf,
                model_path=sdf_variant({"stiffness": k}, pf.model_path))
    for name in ("ferl_varied_8M", "ferl_varied_s1_8M", "ferl_fixed_8M"):
        run("hold_stance_feedback", name, PolicyFile.load(shipped_policy(name)),
            hold_stance_feedback=True)
    for name in V2_POLICIES:
        traces[f"{name} (trained on model v2)"] = run(
            "v2_policies", name, PolicyFile.load(shipped_policy(name)))
    out["wall_s"] = time.perf_counter() - t0
    atomic.write_text(JSON, json.dumps(out, indent=1))
    write_tables(out)
    figure({k: v for k, v in traces.items()
            if k.endswith(("nominal (lagged, 0.01 s, k 2e5, d 20, r 0.01)", "×0.1 (model v2)",
                           "8M (trained on model v2)"))})
    print(f"wrote {JSON} and {FIG} in {out['wall_s']:.0f} s")


def experiments(paths: list[Path], episodes: int) -> None:
    """Adds the census of each policy file to the study's JSON and tables, keeping the rest."""
    pfs = {p.stem: PolicyFile.load(p) for p in paths}  # all checked before any is run
    if not JSON.is_file():
        raise SystemExit(f"{JSON} is missing: run the whole study first")
    out = json.loads(JSON.read_text())
    section = out.setdefault("experiments", {})
    for name, pf in pfs.items():
        res = census(pf, episodes)
        section[name] = dataclasses.asdict(res)
        print(f"experiments {name}: {section[name]}", flush=True)
    atomic.write_text(JSON, json.dumps(out, indent=1))
    write_tables(out)


ROW = ("| {name} | {falls}/{episodes} | **{bounces_per_stance:.2f}** | "
       "{touchdowns_per_stride:.2f} | {flight:.2f} | {speed:.2f} | {gait} | "
       "{bounce_gap_ms:.0f} ms, {bounce_clearance_mm:.1f} mm, {bounce_in_flight:.0%} | "
       "{landing_depth_mm:.1f} / {stance_depth_mm:.1f} |")
HEAD = ("| {what} | falls | bounces per stance | touchdowns per foot per stride | flight | "
        "speed m/s | gait classes | a bounce: air time, ankle rise, share with the other foot up "
        "| sole depth mm: landing / stance (median) |\n|" + "---|" * 9)


def _rows(section: dict, what: str) -> str:
    lines = [HEAD.format(what=what)]
    for name, c in section.items():
        gait = ", ".join(f"{g} {v:.0%}" for g, v in c["gait"].items())
        lines.append(ROW.format(name=name, **{**c, "gait": gait}))
    return "\n".join(lines)


def write_tables(out: dict) -> None:
    """The tables between the markers of docs/stance_bounce.md."""
    drop = ["| setting | lift-offs after landing | debounced | torso rebound mm |",
            "|---|---|---|---|"] + [
        f"| {k} | {d['lift_offs_after_landing']} | {d['debounced_lift_offs']} | "
        f"{d['rebound_mm']:.1f} |" for k, d in out["drop"].items()]
    blocks = {"bounce-policies": _rows(out["policies"], "policy (its own model)"),
              "bounce-settings": _rows(out["settings"], f"{SUBJECT} under"),
              "bounce-drop": "\n".join(drop),
              "bounce-stiffness": _rows(out["stiffness"], "policy × sole stiffness"),
              "bounce-hold": _rows(out["hold_stance_feedback"], "stance feedback held"),
              "bounce-v2": _rows(out["v2_policies"], "trained on model v2")
              if out["v2_policies"] else "(none shipped yet)",
              "bounce-experiments": _rows(out["experiments"], "experiment (its own model)")
              if out.get("experiments") else "(none yet)"}
    write_doc_blocks(DOC, blocks, title="# Stance-foot bounce\n")


def figure(traces):
    """Per trace: both feet's contact force (top) and deepest sole penetration (bottom) over
    1.5 s, each foot's feedforward lift shaded."""
    fig, axes = plt.subplots(2 * len(traces), 1, figsize=(9, 3.6 * len(traces)), sharex=True,
                             gridspec_kw={"height_ratios": [2, 1] * len(traces)})
    for (title, tr), (ax, ax_d) in zip(traces.items(), zip(axes[::2], axes[1::2])):
        t = np.arange(len(tr["k_p"])) * CONTROL_PERIOD
        window = (t >= 3.0) & (t < 4.5)
        for foot, colour in ((0, "tab:blue"), (1, "tab:orange")):
            side = ("left", "right")[foot]
            ax.plot(t[window], tr["force"][window, foot], color=colour, label=f"{side} foot")
            ax_d.plot(t[window], 1000 * tr["depth"][window, foot], color=colour)
            lifting = tr["k_p"][window] == LIFT[foot]
            for a in (ax, ax_d):
                a.fill_between(t[window], 0, 1, where=lifting, color=colour, alpha=0.12,
                               transform=a.get_xaxis_transform(), step="pre")
        ax.set_ylabel("contact force (N)")
        ax_d.set_ylabel("depth (mm)")
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time (s); shaded: that foot's feedforward lift")
    fig.tight_layout()
    FIG.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(FIG, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
