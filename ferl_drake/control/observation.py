"""The paper's 28 observations, its reward and the fall test, as plain functions of the state."""

from __future__ import annotations

import math

import numpy as np

from ferl_drake.model import JOINT_NAMES, StateLayout

OBS_DIM = 28
OBS_NAMES = (
    ["quat_w", "quat_x", "quat_y", "quat_z", "omega_x", "omega_y", "omega_z", "v_x", "v_y", "v_z"]
    + [f"q_{n}" for n in JOINT_NAMES]
    + [f"qd_{n}" for n in JOINT_NAMES]
    + ["k_p", "t_p"]
)
OBS = {name: i for i, name in enumerate(OBS_NAMES)}  # named indices, e.g. OBS["v_x"]
FALL_DROP = 0.4  # m below the start height ends the episode (paper Sec. 2.4)


def fell(height: float, start_height: float) -> bool:
    """The paper's fall rule, the one place it is written: the torso dropped FALL_DROP below
    where it started. Works elementwise on arrays too."""
    return height < start_height - FALL_DROP
UPRIGHT_WEIGHT = 0.05


def observation_map(layout: StateLayout) -> tuple[np.ndarray, np.ndarray]:
    """(D, y0) with obs = D [x; phase] + y0, x = [q; v] the plant state.

    Base quaternion (w, x, y, z), angular and linear velocity of the torso are Drake's floating
    state: expressed in the world frame. A welded (hung) robot reports an identity quaternion
    and zero base velocity.
    """
    nq, nx = layout.nq, layout.nq + layout.nv
    rows = []
    if layout.floating:
        rows += [0, 1, 2, 3] + [nq + i for i in range(6)]
    else:
        rows += [None] * 10
    rows += list(layout.q_joints) + [nq + i for i in layout.v_joints] + [nx, nx + 1]
    D = np.zeros((OBS_DIM, nx + 2))
    for r, c in enumerate(rows):
        if c is not None:
            D[r, c] = 1.0
    y0 = np.zeros(OBS_DIM)
    if not layout.floating:
        y0[0] = 1.0
    return D, y0


def rpy(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """Roll, pitch, yaw (Drake's RollPitchYaw convention, extrinsic x-y-z) of a unit quaternion."""
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = 2.0 * (qw * qy - qz * qx)
    pitch = math.asin(max(-1.0, min(1.0, s)))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def upright_reward(qw: float, qx: float, qy: float, qz: float, vx: float,
                   speed_cap: float | None = None) -> float:
    """r = 1 − 0.05(|pitch| + |roll| + |yaw|) + v_x (paper Eq. 2, angles as magnitudes).

    :param speed_cap: m/s, v_x counted up to it (min(v_x, cap)); None: the paper's, uncapped.
        Beyond the paper: the robust setting's candidate L (docs/evaluation.md)."""
    roll, pitch, yaw = rpy(qw, qx, qy, qz)
    speed = rewarded_speed(vx, speed_cap)
    return 1.0 - UPRIGHT_WEIGHT * (abs(pitch) + abs(roll) + abs(yaw)) + speed


def rewarded_speed(vx: float, speed_cap: float | None = None) -> float:
    """The forward speed a reward counts: v_x, or min(v_x, speed_cap) with a cap (the one rule
    of candidate L, for Ranger Max's reward and a spec robot's forward_velocity term)."""
    return speed_cap if speed_cap is not None and vx > speed_cap else vx  # a NaN stays one


def checked_speed_cap(cap) -> float | None:
    """A reward's speed cap as the envs take it: None or 0 for none, else a finite positive
    number of m/s (a ValueError naming it otherwise)."""
    number = isinstance(cap, (int, float)) and not isinstance(cap, bool)
    if cap is None or (number and cap == 0):
        return None
    if not (number and math.isfinite(cap) and 0 < cap <= 20):
        raise ValueError(f"speed_cap must be 0 (none) or a speed in (0, 20] m/s, got {cap!r}")
    return float(cap)


def reward(obs) -> float:
    """The paper's reward of a 28-observation (quaternion obs[0:4], v_x obs[7])."""
    return upright_reward(*(float(v) for v in obs[:4]), float(obs[7]))


# -- the sagittal mirror ---------------------------------------------------------------------
# Ranger Max, its contacts and the feedforward are mirror images of themselves
# (tests/test_symmetry.py): reflected through the world's x-z plane, a motion stays a motion
# of the same closed loop with the legs swapped and the feedforward half a cycle on (its right
# lift is its left lift mirrored). The hip-roll axes are mirrored in the model, so the joint
# angles and the actions carry over from one leg to the other unchanged.
_LEGS = len(JOINT_NAMES) // 2
_SWAP = np.r_[np.arange(_LEGS, 2 * _LEGS), np.arange(_LEGS)]  # a joint vector, legs swapped
_MIRROR_SIGN_OBS = ("quat_x", "quat_z", "omega_x", "omega_z", "v_y")  # roll, yaw; sideways
MIRROR_OBS_INDEX = np.r_[np.arange(10), 10 + _SWAP, 18 + _SWAP, 26, 27]
MIRROR_OBS_SIGN = np.array([-1.0 if n in _MIRROR_SIGN_OBS else 1.0 for n in OBS_NAMES])
FEEDFORWARD_STATES = 4  # left lift, double stance, right lift, double stance


def mirror_observation(obs):
    """The observations of the mirrored states (rows of 28 raw observations): roll, yaw and
    the sideways velocities negated, the legs' joints swapped, the feedforward's state half a
    cycle on (k_p + 2 mod 4), its time in that state unchanged. An involution."""
    obs = np.asarray(obs, dtype=float)
    out = obs[..., MIRROR_OBS_INDEX] * MIRROR_OBS_SIGN
    out[..., OBS["k_p"]] = np.mod(np.rint(out[..., OBS["k_p"]]) + FEEDFORWARD_STATES // 2,
                                  FEEDFORWARD_STATES)
    return out


def mirror_action_index(n: int) -> np.ndarray:
    """The index that mirrors an action of n entries (8 joint actions, or 9 with ferl_varied's
    T_step, which the mirror leaves as it is): the legs' actions swapped, no signs."""
    if n not in (2 * _LEGS, 2 * _LEGS + 1):
        raise ValueError(f"a Ranger Max action has 8 or 9 entries, got {n}")
    return np.r_[_SWAP, np.arange(2 * _LEGS, n)]


def mirror_action(action):
    """The mirrored actions (rows of 8 or 9 entries; ``mirror_action_index``)."""
    action = np.asarray(action)
    return action[..., mirror_action_index(action.shape[-1])]
