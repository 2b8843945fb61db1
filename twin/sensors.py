"""Sensor models of the twin: the quadrature encoders on the motor shafts."""

from __future__ import annotations

import math

import numpy as np

from twin.params import Params


def joint_zeros(params: Params) -> np.ndarray:
    """True (alpha1, alpha2) when the encoders read zero: the links' mounting offsets, rad."""
    return np.array([params.geometry.rear_joint_zero_rad, params.geometry.front_joint_zero_rad])


class Encoder:
    """Joint angles as the microcontroller counts them: cpr counts per motor turn, times the gear ratio,
    from the encoder's zero (which sits ``joint_zeros`` away from the links' true zero)."""

    def __init__(self, params: Params):
        motor = params.motor
        self.resolution_rad = 2 * math.pi / (motor.encoder_cpr * motor.gear_ratio)
        self.zero_rad = joint_zeros(params)

    def read(self, true_angle_rad):
        """Quantised encoder readings (rad) of the true joint angles (alpha1, alpha2)."""
        return np.round((np.asarray(true_angle_rad) - self.zero_rad) / self.resolution_rad) * self.resolution_rad
