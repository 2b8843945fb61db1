"""The joint PD loop of the microcontroller: discrete, zero-order hold, filtered derivative, saturation."""

from __future__ import annotations

import numpy as np

from twin.params import PD


class JointPD:
    """u = Kp e + D, with D the derivative of e = alpha_ref - alpha through a first-order filter
    (backward Euler at the loop period), clipped to +-v_max; the output is held over the period."""

    def __init__(self, gains: PD, v_max: float, period_s: float):
        self.kp, self.kd, self.tf = gains.kp_v_per_rad, gains.kd_v_s_per_rad, gains.derivative_filter_s
        self.v_max, self.h = v_max, period_s
        self.reset(np.zeros(2))

    def reset(self, measured) -> None:
        """Start from rest, holding the measured angles."""
        self.hold = np.array(measured, dtype=float)
        self._last_error = None
        self._d = np.zeros_like(self.hold)

    def update(self, reference, measured) -> np.ndarray:
        """Voltages (V) for the next period from the references and the encoder readings (rad)."""
        error = np.asarray(reference, dtype=float) - measured
        if self._last_error is not None:
            self._d = (self.tf * self._d + self.kd * (error - self._last_error)) / (self.tf + self.h)
        self._last_error = error
        return np.clip(self.kp * error + self._d, -self.v_max, self.v_max)
