import numpy as np
import pytest

from ferl_drake.diagram import hold_still_feedback
from ferl_drake.gait.record import Rollout, RolloutSchemaError, record


@pytest.fixture(scope="module")
def rollout():
    return record(case="ferl_fixed", feedback=hold_still_feedback(), seconds=1.0)


def test_record_has_the_schema_shapes(rollout):
    n = len(rollout.t)
    assert n == 101 and rollout.t[1] == pytest.approx(0.01)
    assert rollout.base_pose.shape == (n, 7) and rollout.foot_position.shape == (n, 2, 3)
    assert rollout.contact.dtype == bool
    # Standing at the start: both feet carry the weight (49 kg).
    assert rollout.contact[5].all()
    assert rollout.contact_force[5].sum() == pytest.approx(49 * 9.81, rel=0.2)
    assert set(np.unique(rollout.k_p)) <= {0.0, 1.0, 2.0, 3.0}


def test_save_load_round_trip(tmp_path, rollout):
    path = tmp_path / "r.npz"
    rollout.save(path)
    back = Rollout.load(path)
    np.testing.assert_array_equal(back.foot_position, rollout.foot_position)
    assert back.case == "ferl_fixed" and back.dt == rollout.dt


def test_wrong_schema_is_rejected(tmp_path, rollout):
    bad = tmp_path / "bad.npz"
    np.savez(bad, t=np.zeros(3))
    with pytest.raises(RolloutSchemaError, match="is not a ferl_drake.rollout.v1 file"):
        Rollout.load(bad)
    short = tmp_path / "short.npz"
    fields = {k: getattr(rollout, k) for k in ("t", "base_pose", "base_velocity",
                                                "joint_angles", "joint_velocities", "k_p",
                                                "t_p", "t_step", "contact", "contact_force")}
    fields["foot_position"] = rollout.foot_position[:-1]
    np.savez(short, schema="ferl_drake.rollout.v1", case="x", dt=0.01, start_height=1.0,
             fell_at=np.nan, leg_length=0.96, **fields)
    with pytest.raises(RolloutSchemaError, match="foot_position has shape"):
        Rollout.load(short)
    with pytest.raises(RolloutSchemaError, match="not found"):
        Rollout.load(tmp_path / "none.npz")


def test_feet_without_contact_geometry_are_rejected(tmp_path):
    from ferl_drake.diagram import build_diagram
    from ferl_drake.model import MODEL_PATH

    text = MODEL_PATH.read_text()
    start = text.index('<collision name="left_sole_0">')
    end = text.index("</link>", start)
    stripped = text[:start] + text[end:]  # the left foot loses its four sole spheres
    path = tmp_path / "no_soles.sdf"
    path.write_text(stripped)
    fd = build_diagram("ferl_fixed", feedback=hold_still_feedback(), model_path=path)
    with pytest.raises(ValueError, match="left_foot has no collision geometry"):
        record(fd, seconds=0.1)
