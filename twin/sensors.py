"""Sensor models of the twin: the quadrature encoders on the motor shafts."""

from __future__ import annotations

import math

import numpy as np

from twin.params import Motor


class Encoder:
    """Joint angle as the microcontroller counts it: cpr counts per motor turn, times the gear ratio."""

    def __init__(self, motor: Motor):
        self.resolution_rad = 2 * math.pi / (motor.encoder_cpr * motor.gear_ratio)

    def read(self, angle_rad):
        """Quantised joint angle(s), rad (the count times the resolution)."""
        return np.round(np.asarray(angle_rad) / self.resolution_rad) * self.resolution_rad
