"""PurcellSwimmer-v0: swim forward (world +x, the heading the swimmer is put in at), Swimmer-v5's task on the real
robot: the reward is the central link's speed along +x less the motors' electrical power's cost (docs/design.md
§11)."""

from __future__ import annotations

import math

import numpy as np

from purcell_twin.envs.base import SPEED_BOUND_MPS, TwinEnv

START_POSE = (-1.5, 0.0, 0.0)  # m, m, rad: 0.5 m from the pool's -x wall, 3.5 m of water ahead


class PurcellSwimmerEnv(TwinEnv):
    """Observation (float32): the encoders' readings (rad) and rates (rad/s), the clock's sin and cos, the
    newest motion-capture sample's age (s), then that sample's float pose as x, y (m), cos and sin of its yaw,
    and the float's velocity from the two newest samples (x, y m/s; yaw rate rad/s). ``info`` holds the truth.
    Keyword arguments: those of :class:`TwinEnv`, and ``start_pose`` (x m, y m, heading rad; default
    (-1.5, 0, 0))."""

    TASK_NAMES = (
        "float_x_m",
        "float_y_m",
        "float_cos_yaw",
        "float_sin_yaw",
        "float_vx_mps",
        "float_vy_mps",
        "float_yaw_rate_rad_s",
    )

    def __init__(self, *, start_pose: tuple[float, float, float] = START_POSE, **kwargs):
        super().__init__(start_pose=start_pose, **kwargs)

    def _task_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        x, y = self.pool_half_m
        high = np.array([x, y, 1.0, 1.0, SPEED_BOUND_MPS, SPEED_BOUND_MPS, self.rate_bound])
        return -high, high

    def _task_observation(self) -> tuple[float, ...]:
        _, pose, velocity = self.mocap.newest()
        x, y, yaw = pose.tolist()
        return (x, y, math.cos(yaw), math.sin(yaw), *velocity.tolist())

    def _task_reward(self, pose0: np.ndarray, pose1: np.ndarray) -> tuple[float, dict]:
        forward = float(pose1[0] - pose0[0]) / self.dt
        return forward, {"forward_speed_mps": forward}
