"""Bring your own robot: a small biped from an SDF to a spec, an env, a training run and a gait.

    python examples/bring_your_own_robot.py --out runs/byo --steps 200000

docs/robots.md walks through it. The robot is written here (``write_biped``): a 7 kg biped
with four joints a leg (hip roll, hip pitch, knee, ankle) and flat feet with four contact
spheres each; its spec (``biped_spec``) gives it the paper's stepping feedforward (left
lift, double stance, right lift, double stance; the cosine lift of Eq. 1 on hip and knee).
The run trains the Table-1 PPO (configs/ferl_fixed.yaml's hyper-parameters, SB3) through
``gymnasium.make("ferl_drake/Robot-v0", spec=...)``, then rolls the policy out and names the
gait from its footfalls (Hildebrand's duty factors and phases, the biped classifier).
tests/test_bring_your_own_robot.py runs it in seconds.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

TORSO = (0.20, 0.24, 0.12, 5.0)  # x, y, z (m), mass (kg)
THIGH = (0.20, 0.6)  # length (m), mass (kg)
SHIN = (0.20, 0.4)
FOOT = (0.10, 0.05, 0.02, 0.2)  # x, y, z, mass
HIP_Y = 0.08  # m, each hip's distance from the middle
SPHERE = 0.01  # m, the contact spheres' radius


def _box_inertia(m, x, y, z) -> str:
    ixx, iyy, izz = (m * (y * y + z * z) / 12, m * (x * x + z * z) / 12,
                     m * (x * x + y * y) / 12)
    return (f"<inertial><mass>{m}</mass><inertia><ixx>{ixx:.6g}</ixx><iyy>{iyy:.6g}</iyy>"
            f"<izz>{izz:.6g}</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>")


def _link(name, pose, m, size, visual=True, collision="") -> str:
    x, y, z = size
    vis = (f"<visual name='{name}_visual'><geometry><box><size>{x} {y} {z}</size></box>"
           f"</geometry></visual>") if visual else ""
    return (f"<link name='{name}'><pose>{pose}</pose>{_box_inertia(m, x, y, z)}{vis}"
            f"{collision}</link>")


def _joint(name, parent, child, pose, effort=40.0, axis="0 1 0") -> str:
    return (f"<joint name='{name}' type='revolute'><parent>{parent}</parent><child>{child}"
            f"</child><pose>{pose}</pose><axis><xyz>{axis}</xyz><limit><lower>-2.5</lower>"
            f"<upper>2.5</upper><effort>{effort}</effort><velocity>30</velocity></limit>"
            f"</axis></joint>")


def biped_sdf() -> str:
    """The biped's SDF (every pose in the model frame: the legs hang straight down)."""
    tx, ty, tz, tm = TORSO
    lt, mt = THIGH
    ls, ms = SHIN
    fx, fy, fz, fm = FOOT
    hip_z = -tz / 2
    parts = [_link("torso", "0 0 0 0 0 0", tm, (tx, ty, tz))]
    for side, sy in (("left", HIP_Y), ("right", -HIP_Y)):
        knee_z, ankle_z = hip_z - lt, hip_z - lt - ls
        spheres = "".join(
            f"<collision name='{side}_sole_{i}'><pose>{px} {py} {-fz / 2} 0 0 0</pose><geometry>"
            f"<sphere><radius>{SPHERE}</radius></sphere></geometry><surface><friction><ode>"
            f"<mu>1.0</mu><mu2>1.0</mu2></ode></friction></surface></collision>"
            for i, (px, py) in enumerate([(fx / 2, fy / 2), (fx / 2, -fy / 2),
                                          (-fx / 2, fy / 2), (-fx / 2, -fy / 2)]))
        parts += [
            _link(f"{side}_hip", f"0 {sy} {hip_z} 0 0 0", 0.1, (0.04, 0.04, 0.04),
                  visual=False),
            _joint(f"{side}_hip_roll", "torso", f"{side}_hip", "0 0 0 0 0 0", axis="1 0 0"),
            _link(f"{side}_thigh", f"0 {sy} {hip_z - lt / 2} 0 0 0", mt, (0.04, 0.04, lt)),
            _link(f"{side}_shin", f"0 {sy} {knee_z - ls / 2} 0 0 0", ms, (0.03, 0.03, ls)),
            _link(f"{side}_foot", f"0.02 {sy} {ankle_z - fz / 2} 0 0 0", fm, (fx, fy, fz),
                  collision=spheres),
            _joint(f"{side}_hip_pitch", f"{side}_hip", f"{side}_thigh",
                   f"0 0 {lt / 2} 0 0 0"),
            _joint(f"{side}_knee", f"{side}_thigh", f"{side}_shin", f"0 0 {ls / 2} 0 0 0"),
            _joint(f"{side}_ankle", f"{side}_shin", f"{side}_foot",
                   f"-0.02 0 {fz / 2} 0 0 0", effort=20.0),
        ]
    # Drake's SDF parser gives each joint with an effort limit an actuator (the PD's).
    return ("<?xml version='1.0'?><sdf version='1.9' xmlns:drake='http://drake.mit.edu'>"
            "<model name='small_biped'>" + "".join(parts) + "</model></sdf>")


def biped_spec(model_path: str | Path) -> dict:
    """The biped's robot spec as plain data (what a user writes in YAML)."""
    stance = [-0.35, 0.7, -0.35]  # hip pitch, knee, ankle (rad): a crouch, the foot flat
    lifted = [-0.75, 1.4, -0.55]

    def lift(side):
        return [{"joint": f"{side}_{j}", "law": "cosine_lift", "start": a, "end": b}
                for j, a, b in zip(("hip_pitch", "knee", "ankle"), stance, lifted)]

    return {
        "name": "small_biped",
        "model": str(model_path),
        "base_body": "torso",
        "joints": [f"{s}_{j}" for s in ("left", "right")
                   for j in ("hip_roll", "hip_pitch", "knee", "ankle")],
        "feet": ["left_foot", "right_foot"],
        "stance": [0.0, *stance] * 2,
        "states": [{"name": "left_lift", "duration": "period", "targets": lift("left")},
                   {"name": "double_stance_1", "duration": "period_fraction", "fraction": 0.25},
                   {"name": "right_lift", "duration": "period", "targets": lift("right")},
                   {"name": "double_stance_2", "duration": "period_fraction",
                    "fraction": 0.25}],
        "kp": 150.0,
        "kd": 4.0,
        "fixed_t_step": 0.3,
        "t_step_range": [0.15, 0.45],
        "feedback_scale": [0.3] * 8,
        "rl_scale": [0.8] * 8,
        "fall_drop": 0.15,
    }


def write_biped(folder: str | Path) -> Path:
    """Writes small_biped.sdf and small_biped.yaml (the spec) into `folder`; returns the spec's
    path."""
    import yaml

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "small_biped.sdf").write_text(biped_sdf())
    spec = folder / "small_biped.yaml"
    spec.write_text(yaml.safe_dump(biped_spec("small_biped.sdf"), sort_keys=False))
    return spec


def ppo_kwargs(n_steps: int) -> dict:
    """SB3 PPO arguments from the shipped Table-1 config (configs/ferl_fixed.yaml)."""
    import torch

    from ferl_drake.resources import case_config
    from ferl_drake.training.config import load_config

    c = load_config(case_config("ferl_fixed"))
    h, net = c.hyperparameters, c.network_settings
    return dict(learning_rate=h.learning_rate, n_steps=n_steps, batch_size=min(h.batch_size,
                n_steps), n_epochs=h.num_epoch, gamma=h.gamma, gae_lambda=h.lambd,
                clip_range=h.epsilon, ent_coef=h.beta,
                policy_kwargs=dict(net_arch=[net.hidden_units] * net.num_layers,
                                   activation_fn=torch.nn.SiLU,
                                   log_std_init=math.log(net.init_action_std)))


def rollout(env, act, seconds: float, seed: int = 0) -> dict:
    """One episode of `act(obs)` (to a fall or `seconds`): contact flags, forward speed."""
    obs, info = env.reset(seed=seed)
    contacts, vx, terminated = [], [], False
    for _ in range(int(round(seconds / 0.01))):
        obs, _, terminated, truncated, info = env.step(act(obs))
        contacts.append(info["contacts"])
        vx.append(info["vx"])
        if terminated or truncated:
            break
    return {"contact": np.array(contacts, bool).reshape(-1, 2), "vx": np.array(vx),
            "fell": bool(terminated)}


def gait_of(record: dict, skip: float = 1.0) -> dict:
    """The biped gait class (ferl_drake.gait.metrics, after the first `skip` s), the footfall
    pattern (duty factor and phase per foot, Hildebrand) and the stride-time CV."""
    from ferl_drake.gait.footfalls import footfall_pattern
    from ferl_drake.gait.metrics import classify, gait_metrics
    from ferl_drake.gait.stride import stride_starts

    c, vx = record["contact"], record["vx"]
    out = {"seconds": round(len(c) * 0.01, 2), "fell": record["fell"],
           "mean_vx": float(vx.mean()) if len(c) else 0.0}
    k = int(round(skip / 0.01))
    if record["fell"]:
        out["gait"] = "fall"
    elif len(c) - k < 100:
        out["gait"] = "too short"
    else:
        out["gait"] = classify(gait_metrics(c[k:], 0.01, vx[k:]))[0]
    try:
        p = footfall_pattern(c[k:], 0.01)
        out.update(duty=p.duty.round(3).tolist(), phase=p.phase.round(3).tolist(),
                   stride_s=round(p.period, 3))
        starts = np.diff(stride_starts(c[k:], 0.01)) * 0.01
        out["stride_cv"] = float(starts.std() / starts.mean()) if len(starts) > 2 else None
    except ValueError as e:
        out["footfalls"] = str(e)
    return out


def train(spec, case: str, steps: int, seed: int, n_envs: int = 4):
    """SB3's PPO with the Table-1 hyper-parameters on `n_envs` envs, observations normalized
    (VecNormalize, clipped at ±5: the project's trainer's choices); returns act(obs)."""
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import ferl_drake

    # Table 1's 20,480 transitions an update over 16 envs; fewer for a short run
    n_steps = min(1280, max(64, steps // (4 * n_envs)))
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ferl_drake.ROBOT_ENV_ID, spec=spec,
                                                      case=case)] * n_envs),
                        norm_reward=False, clip_obs=5.0)
    venv.seed(seed)
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **ppo_kwargs(n_steps))
    model.learn(total_timesteps=steps)
    venv.training = False
    return lambda obs: model.predict(venv.normalize_obs(obs), deterministic=True)[0]


def evaluate(env, act, episodes: int, seconds: float, seed: int = 10_000) -> dict:
    """`episodes` rollouts on seeds seed, seed + 1, … (disjoint from training's), by the
    toolkit's protocol for spec robots (falls with their Wilson 95 % interval, gait classes,
    speed), and the first episode's footfall pattern."""
    from ferl_drake.evaluation.robot import robot_episodes

    return {**robot_episodes(env, act, episodes, seed, seconds),
            "first": gait_of(rollout(env, act, seconds, seed))}


def main(argv=None):
    import gymnasium as gym

    import ferl_drake
    from ferl_drake.robot import check, load_spec

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/byo"))
    ap.add_argument("--case", default="ferl_fixed", choices=["rl", "ferl_fixed", "ferl_varied"])
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args(argv)
    if args.steps < 64 or args.episodes < 1 or not args.seconds > 0:
        ap.error("--steps must be >= 64, --episodes >= 1 and --seconds > 0")
    spec_path = write_biped(args.out)
    spec = load_spec(spec_path)
    check(spec)  # names any field that does not fit the model, before anything simulates
    env = gym.make(ferl_drake.ROBOT_ENV_ID, spec=spec, case=args.case)
    hold = np.zeros(env.action_space.shape)
    result = {"spec": spec_path.name, "case": args.case, "steps": args.steps,
              "feedforward_alone": evaluate(env, lambda obs: hold, args.episodes,
                                            args.seconds),
              "trained": {}}
    for seed in args.seeds:
        act = train(spec, args.case, args.steps, seed)
        result["trained"][str(seed)] = evaluate(env, act, args.episodes, args.seconds)
        print(f"seed {seed}: {result['trained'][str(seed)]}", flush=True)
    (args.out / "result.json").write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
