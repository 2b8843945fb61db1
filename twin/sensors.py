"""Sensor models of the twin: the quadrature encoders on the motor shafts."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from twin.params import Robot


def joint_zeros(params: Robot) -> np.ndarray:
    """True (alpha1, alpha2) when the encoders read zero: the links' mounting offsets, rad."""
    return np.array([params.geometry.rear_joint_zero_rad, params.geometry.front_joint_zero_rad])


class Encoder:
    """Joint angles as the microcontroller counts them: cpr counts per motor turn, times the gear ratio,
    from the encoder's zero (which sits ``joint_zeros`` away from the links' true zero)."""

    def __init__(self, params: Robot):
        motor = params.motor
        self.resolution_rad = 2 * math.pi / (motor.encoder_cpr * motor.gear_ratio)
        self.zero_rad = joint_zeros(params)
        _quantise(np.zeros(2), self.zero_rad, self.resolution_rad)  # compile at start-up

    def read(self, true_angle_rad):
        """Quantised encoder readings (rad) of the true joint angles (..., 2): (alpha1, alpha2)."""
        angles = np.ascontiguousarray(true_angle_rad, dtype=float)
        return _quantise(angles.reshape(-1), self.zero_rad, self.resolution_rad).reshape(angles.shape)


@njit(cache=True)
def _quantise(angles, zero, resolution):
    """round((angle - zero) / resolution) * resolution, the zeros repeating along the flat array."""
    out = np.empty_like(angles)
    for i in range(angles.shape[0]):
        out[i] = np.rint((angles[i] - zero[i % zero.shape[0]]) / resolution) * resolution
    return out
