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
FALL_DROP = 0.4  # m below the start height ends the episode (paper Sec. 2.4)
UPRIGHT_WEIGHT = 0.05


class ObservationBuilder:
    """Maps the plant state x = [q; v] and the phase (k_p, t_p) to the 28-vector.

    Base quaternion (w, x, y, z), angular and linear velocity of the torso are Drake's floating
    state: expressed in the world frame. A welded (hung) robot reports an identity quaternion
    and zero base velocity.
    """

    def __init__(self, layout: StateLayout):
        self.layout = layout
        nq = layout.nq
        if layout.floating:
            base = [0, 1, 2, 3, nq + 0, nq + 1, nq + 2, nq + 3, nq + 4, nq + 5]
        else:
            base = []
        self._index = np.array(
            base + list(layout.q_joints) + list(nq + layout.v_joints), dtype=np.intp
        )
        self._buffer = np.zeros(OBS_DIM)
        if not layout.floating:
            self._buffer[0] = 1.0
        self._start = 0 if layout.floating else 10

    def __call__(self, x: np.ndarray, phase: np.ndarray) -> np.ndarray:
        obs = self._buffer.copy()
        obs[self._start:26] = x[self._index]
        obs[26:] = phase
        return obs


def rpy(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """Roll, pitch, yaw (Drake's RollPitchYaw convention, extrinsic x-y-z) of a unit quaternion."""
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = 2.0 * (qw * qy - qz * qx)
    pitch = math.asin(max(-1.0, min(1.0, s)))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


def reward(obs: np.ndarray) -> float:
    """r = 1 − 0.05(|pitch| + |roll| + |yaw|) + v_x (paper Eq. 2, angles as magnitudes)."""
    roll, pitch, yaw = rpy(obs[0], obs[1], obs[2], obs[3])
    return 1.0 - UPRIGHT_WEIGHT * (abs(pitch) + abs(roll) + abs(yaw)) + float(obs[7])
