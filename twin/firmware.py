"""The joint PD loop of the microcontroller: discrete, zero-order hold, filtered derivative, saturation."""

from __future__ import annotations

import numpy as np
from numba import njit

from twin.params import PD


class JointPD:
    """u = Kp e + D, with D the derivative of e = alpha_ref - alpha through a first-order filter
    (backward Euler at the loop period), clipped to +-v_max; the output is held over the period."""

    def __init__(self, gains: PD, v_max: float, period_s: float):
        self.kp, self.kd, self.tf = gains.kp_v_per_rad, gains.kd_v_s_per_rad, gains.derivative_filter_s
        self.v_max, self.h = v_max, period_s
        self.reset(np.zeros(2))
        _pd_law(np.zeros(2), np.zeros(2), np.zeros(2), 0.0, 0.0, 0.0, 1.0, 1.0)  # compile at start-up

    def reset(self, measured) -> None:
        """Start from rest, holding the measured angles."""
        self.hold = np.array(measured, dtype=float)
        self._last_error: np.ndarray | None = None
        self._d = np.zeros(len(self.hold))

    def loop_state(self) -> tuple[bool, np.ndarray, np.ndarray]:
        """For a compiled loop that runs the update itself (twin.control_loop): whether its next update is
        the first since the reset (which takes the error as the last one), and the last error and the
        derivative state, arrays it updates in place."""
        first = self._last_error is None
        if self._last_error is None:
            self._last_error = np.zeros(len(self.hold))
        return first, self._last_error, self._d

    def update(self, reference, measured) -> np.ndarray:
        """Voltages (V) for the next period from the references and the encoder readings (rad)."""
        error = reference - measured
        if self._last_error is None:
            self._last_error = error
        return _pd_law(error, self._last_error, self._d, self.kp, self.kd, self.tf, self.h, self.v_max)


@njit(cache=True)
def _pd_law(error, last_error, d_state, kp, kd, tf, h, v_max):
    """One update of the filtered-derivative PD, in place on the derivative state and last error."""
    out = np.empty(error.shape[0])
    for j in range(error.shape[0]):
        d_state[j] = (tf * d_state[j] + kd * (error[j] - last_error[j])) / (tf + h)
        last_error[j] = error[j]
        out[j] = min(max(kp * error[j] + d_state[j], -v_max), v_max)
    return out
