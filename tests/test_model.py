import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from ferl_drake.model import (
    JOINT_NAMES,
    MODEL_PATH,
    ModelError,
    PlantOptions,
    StateLayout,
    add_ranger_max,
    standing_positions,
)
from ferl_drake.resources import checkout_script


def build(**kw):
    builder = DiagramBuilder()
    plant, sg = add_ranger_max(builder, **kw)
    return plant, sg


def test_sdf_has_named_joints_limits_and_actuators():
    plant, _ = build()
    assert plant.num_actuators() == 8
    assert plant.num_positions() == 7 + 8  # floating base + 8 joints
    for name in JOINT_NAMES:
        joint = plant.GetJointByName(name)
        assert joint.type_name() == "revolute"
        lo, hi = joint.position_lower_limits()[0], joint.position_upper_limits()[0]
        assert -np.pi < lo < hi < np.pi, name
        assert joint.velocity_upper_limits()[0] == pytest.approx(10.0)
        actuator = plant.GetJointActuatorByName(name)
        assert actuator.effort_limit() == pytest.approx(200.0)
    knee = plant.GetJointByName("left_knee")
    assert knee.position_lower_limits()[0] == 0.0  # knees do not hyper-extend


def test_mass_is_human_size_and_symmetric():
    plant, _ = build()
    ctx = plant.CreateDefaultContext()
    assert 40.0 < plant.CalcTotalMass(ctx) < 80.0
    for part in ("hip", "thigh", "shank", "foot"):
        left = plant.GetBodyByName(f"left_{part}")
        right = plant.GetBodyByName(f"right_{part}")
        assert left.default_mass() == right.default_mass() > 0


def test_pd_gains_are_set_on_every_actuator():
    plant, _ = build(options=PlantOptions(kp=321.0, kd=12.0))
    for name in JOINT_NAMES:
        gains = plant.GetJointActuatorByName(name).get_controller_gains()
        assert (gains.p, gains.d) == (321.0, 12.0)


def test_standing_positions_put_the_soles_on_the_ground():
    plant, sg = build()
    q = standing_positions(plant, sg, np.zeros(8))
    layout = StateLayout.of(plant)
    # Straight legs: hip height = thigh + shank + ankle height (0.45 + 0.45 + 0.06).
    assert q[6] == pytest.approx(0.96, abs=1e-9)
    assert np.all(q[layout.q_joints] == 0)


# Each shipped model version's SHA-256: a model edit must be a new version (the policies
# trained on a version run on it), never a change of a committed file.
MODEL_SHA256 = {
    "ranger_max_v1": "522c63b0b34f7139599f9989f9f261c918f3cae3952257007c747d42106f5bd7",
    "ranger_max_v2": "234ba8fd7684cccaec9096fdbcb33e5780ad6cc06ca99c4caf896121090de9e3",
    "quadruped_v1": "edd503e138223a4414c650953f563e1f26f312276e498a9ec421b3293469eb4a",
}


def test_committed_sdfs_are_what_the_generator_writes_and_versions_never_change():
    import hashlib
    import json

    from ferl_drake.resources import CURRENT_MODEL, MODEL_ALIASES, data_dir, model_file

    written = {}
    for name in ("generate_ranger_max.py", "generate_quadruped.py"):
        gen = Path(MODEL_PATH).with_name(name)
        out = subprocess.run([sys.executable, "-c", (
            "import importlib.util, sys, json;"
            f"spec = importlib.util.spec_from_file_location('g', {str(gen)!r});"
            "m = importlib.util.module_from_spec(spec); spec.loader.exec_module(m);"
            "sys.stdout.write(json.dumps({v: m.sdf_text(**kw) for v, kw in m.VERSIONS.items()}))"
        )], capture_output=True, text=True, check=True)
        written.update(json.loads(out.stdout))
    shipped = {p.stem for p in data_dir().glob("*.sdf")}
    assert shipped == set(written) == set(MODEL_SHA256)  # no unversioned model file
    for version, text in written.items():
        assert model_file(version).read_text() == text
        assert hashlib.sha256(text.encode()).hexdigest() == MODEL_SHA256[version], version
    assert MODEL_ALIASES["ranger_max"] == CURRENT_MODEL
    assert model_file("ranger_max") == model_file(CURRENT_MODEL) == Path(MODEL_PATH)


def contact_stiffness(plant, sg) -> dict[str, float]:
    """point_contact_stiffness of every collision geometry, by name."""
    inspector = sg.model_inspector()
    out = {}
    for body in plant.GetBodyIndices(plant.GetModelInstanceByName("ranger_max")):
        for g in plant.GetCollisionGeometriesForBody(plant.get_body(body)):
            props = inspector.GetProximityProperties(g)
            out[inspector.GetName(g).split("::")[-1]] = props.GetProperty(
                "material", "point_contact_stiffness")
    return out


def test_model_v2_soles_are_ten_times_softer_than_v1():
    v2 = contact_stiffness(*build())
    v1 = contact_stiffness(*build(model_path=Path(MODEL_PATH).with_name("ranger_max_v1.sdf")))
    assert v1.keys() == v2.keys()
    soles = [k for k in v2 if "_sole_" in k]
    assert len(soles) == 8
    for name in v2:
        assert v2[name] == pytest.approx(2e4 if name in soles else 2e5)
        assert v1[name] == pytest.approx(2e5)


def test_missing_model_is_a_clear_error(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        build(model_path=tmp_path / "nope.sdf")


def test_malformed_model_is_a_clear_error(tmp_path):
    bad = tmp_path / "bad.sdf"
    bad.write_text("<sdf version='1.9'><model name='x'><link name='a'></model>")
    with pytest.raises(ModelError, match="not well-formed"):
        build(model_path=bad)


def test_model_without_the_joints_is_a_clear_error(tmp_path):
    bad = tmp_path / "other.sdf"
    bad.write_text("<sdf version='1.9'><model name='x'><link name='a'/></model></sdf>")
    with pytest.raises(ModelError, match="lacks the joints"):
        build(model_path=bad)


def test_tamsi_is_rejected_because_it_ignores_the_pd_gains():
    with pytest.raises(ValueError, match="sap/lagged/similar"):
        PlantOptions(discrete_contact_approximation="tamsi")


@pytest.mark.parametrize("old,new,match", [
    ("<mass>30</mass>", "<mass>-30</mass>", "failed to parse"),
    ("<ixx>1.224</ixx><iyy>1.05625</iyy>", "<ixx>9.0</ixx><iyy>1.05625</iyy>",
     "invalid inertia"),
    ("<mass>30</mass>", "<mass>0</mass>", "failed to parse|masses must be positive"),
])
def test_physically_impossible_models_are_refused(tmp_path, old, new, match):
    text = MODEL_PATH.read_text()
    assert old in text
    bad = tmp_path / "bad.sdf"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(ModelError, match=match):
        add_ranger_max(DiagramBuilder(), model_path=bad)


def test_sole_variants_come_from_the_generator_and_change_only_the_soles(tmp_path):
    """The stance-bounce study's model variants: the soles' stiffness and dissipation scaled,
    or their radius set with the lowest point kept; every other geometry as shipped."""
    gen = checkout_script("models/generate_ranger_max.py")
    assert gen.variant("ranger_max_v2") == Path(MODEL_PATH).read_text()

    def props(text):
        path = tmp_path / "m.sdf"
        path.write_text(text)
        plant, sg = build(model_path=path)
        inspector, out = sg.model_inspector(), {}
        ctx = plant.CreateDefaultContext()
        for body in plant.GetBodyIndices(plant.GetModelInstanceByName("ranger_max")):
            b = plant.get_body(body)
            for g in plant.GetCollisionGeometriesForBody(b):
                p = inspector.GetProximityProperties(g)
                r = inspector.GetShape(g).radius()
                z = (plant.EvalBodyPoseInWorld(ctx, b).multiply(
                    inspector.GetPoseInFrame(g).translation()))[2] - r
                out[inspector.GetName(g).split("::")[-1]] = (
                    p.GetProperty("material", "point_contact_stiffness"),
                    p.GetProperty("material", "hunt_crossley_dissipation"), r, round(z, 12))
        return out

    base = props(gen.variant("ranger_max_v2"))
    soft = props(gen.variant("ranger_max_v2", stiffness=0.1, dissipation=2.0, sole_radius=0.02))
    assert set(base) == set(soft)
    for name, (k, d, r, z) in base.items():
        if "_sole_" in name:
            assert soft[name] == pytest.approx((0.1 * k, 2 * d, 0.02, z), abs=1e-9)
        else:
            assert soft[name] == (k, d, r, z)
