import json
import os

# One thread per test process: the suite runs on 2 cores and the models are tiny.
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import pytest

from ferl_drake.control.feedforward import FeedforwardParams, feedforward_angles
from ferl_drake.diagram import ActionScale


@pytest.fixture
def standing_action_rl():
    """The rl-case action whose joint targets are the feedforward's foot-down posture θ1."""
    theta1 = feedforward_angles(1, 0.0, 0.4, FeedforwardParams())
    return theta1 / np.tile(ActionScale().joint, 2)


def random_policy(act_dim=9, hidden=(32, 32), seed=0, case="ferl_varied"):
    """An untrained MLP in the policy-file format (weights from torch's default init)."""
    import torch

    from ferl_drake.control.actor import build_mlp
    from ferl_drake.control.policy import PolicyFile

    torch.manual_seed(seed)
    net = build_mlp(28, hidden, act_dim, "tanh")
    rng = np.random.default_rng(seed)
    return PolicyFile(
        state_dict={k: v.detach().numpy().copy() for k, v in net.state_dict().items()},
        hidden=tuple(hidden), obs_dim=28, act_dim=act_dim,
        obs_mean=rng.normal(0, 0.1, 28), obs_var=rng.uniform(0.5, 2.0, 28), case=case)


def closed_loop_observations(case, pf, q_start, steps, control_period=0.01):
    """The observations of `build_diagram(case, feedback=pf)` started at `q_start`, at each of
    its first `steps` control ticks and before (steps + 1 rows): what an env driven by the same
    policy must reproduce."""
    from ferl_drake.diagram import build_diagram

    fd = build_diagram(case, feedback=pf)
    ctx = fd.diagram.CreateDefaultContext()
    fd.plant.SetPositions(fd.plant.GetMyMutableContextFromRoot(ctx), q_start)
    sim = fd.simulator(ctx)
    sim.Initialize()
    port = fd.diagram.GetOutputPort("observation")
    out = [port.Eval(ctx).copy()]
    for k in range(1, steps + 1):
        sim.AdvanceTo(k * control_period)
        out.append(port.Eval(ctx).copy())
    return fd, np.array(out)


def env_observations(env, pf, steps):
    """The observations of `env` driven by policy file `pf` from a noise-free reset (seed 0):
    steps + 1 rows, to set beside `closed_loop_observations`."""
    from ferl_drake.control.policy import NeuralPolicy

    policy = NeuralPolicy(pf)
    obs, _ = env.reset(seed=0, options={"init_noise": 0.0})
    out = [obs]
    for _ in range(steps):
        obs, *_ = env.step(policy.act(obs))
        out.append(obs)
    return np.array(out)


def strict_loads(text: str):
    """json.loads as a strict reader (JavaScript's JSON.parse, jq) parses: NaN and Infinity
    are not JSON."""
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} is not JSON"))


def felt_friction(fd, sole: float = 1.0) -> float:
    """The foot–ground μ of a built diagram's plant: its ground geometry's Coulomb μ (read
    from the scene graph) combined with the soles' μ as Drake's contact solve combines them."""
    from ferl_drake.model import combined_friction

    plant, inspector = fd.plant, fd.scene_graph.model_inspector()
    (ground,) = plant.GetCollisionGeometriesForBody(plant.world_body())
    mu = inspector.GetProximityProperties(ground).GetProperty(
        "material", "coulomb_friction").static_friction()
    return combined_friction(mu, sole)


def analysis_script(name: str):
    """analysis/<name>.py loaded as a module (the scripts are not a package)."""
    from ferl_drake.resources import checkout_script

    return checkout_script(f"analysis/{name}.py")


@pytest.fixture(autouse=True, scope="session")
def _sb3_logs_in_a_temporary_folder(tmp_path_factory):
    """SB3's `learn` without a logger writes an SB3-<time> folder into the system's temporary
    folder, one per call; the suite's go into pytest's own, which it prunes."""
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3"))


# `make test` deals whole files to its two workers (--dist loadfile) in collection order
# (--no-loadscope-reorder: xdist would deal the files with the most tests first). The longest
# files go first, so that the two workers finish together instead of one waiting on a long file
# dealt last. Longest first as timed per file in one `make test` (2026-12-24); a file left off
# only costs balance, never a test.
LONGEST_FIRST = ("test_resume.py", "test_training.py", "test_reliability.py", "test_sweep.py",
                 "test_fast.py", "test_unit_quaternion.py", "test_robot_training.py",
                 "test_analyze.py", "test_return_map.py", "test_evaluate.py",
                 "test_robot_env.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: files stay whole
