"""Motion capture of the float: its planar pose at a fixed rate, with latency, Gaussian noise and packet
loss, reproducible from a seed, taken from a plant's recorded truth. The mocap site sits straight above
the central link's origin, so the float's (x, y, yaw) is the central link's pose."""

from __future__ import annotations

import bisect
from collections.abc import Callable

import numpy as np

from twin.params import Mocap
from twin.trajectory import Trajectory


class MotionCapture:
    """Samples the recorded pose of a plant at k / rate; each sample arrives ``delay_s`` later, or never.
    With ``truth`` (the plant's record), :meth:`poll` captures from it: the controllers' pose measurements."""

    def __init__(self, settings: Mocap, truth: Callable[[], Trajectory] | None = None):
        self.settings, self.truth = settings, truth
        self.rng = np.random.default_rng(settings.seed)
        self._noise_sd = np.array([settings.noise_m, settings.noise_m, settings.noise_rad])  # m, m, rad
        self._next = 0  # index k of the next capture time k / rate
        self.capture_t: list[float] = []
        self.pose: list[np.ndarray] = []
        self.arrived: list[bool] = []

    def observe(self, t: np.ndarray, pose: np.ndarray) -> None:
        """Capture every sample time up to t[-1] not captured yet, from the true poses (interpolated)."""
        s = self.settings
        times, until = [], t[-1] + 1e-9
        while self._next / s.rate_hz <= until:
            times.append(self._next / s.rate_hz)
            self._next += 1
        if not times:
            return
        at = np.array(times)
        true = np.empty((len(at), 3))
        for k in range(3):
            true[:, k] = np.interp(at, t, pose[:, k])
        noise = self.rng.normal(size=(len(at), 3)) * self._noise_sd
        self.capture_t.extend(times)
        self.pose.extend(true + noise)
        self.arrived.extend([self.rng.random() >= s.loss for _ in times])  # random(n)'s draws, one at a time

    def poll(self, now_s: float) -> None:
        """Capture every sample time up to ``now_s`` from the plant's record (the plant is at ``now_s``)."""
        if self.truth is not None and self._next / self.settings.rate_hz <= now_s + 1e-9:
            record = self.truth()
            self.observe(record.t, record.pose)

    def complete_until_s(self, now_s: float) -> float:
        """Every sample captured before ``now_s - delay_s`` that will arrive has arrived (s)."""
        return now_s - self.settings.delay_s

    def received(self, now_s: float, since_s: float = -np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Samples captured at or after ``since_s`` that have reached the controller by ``now_s``: capture
        times (s) and poses (x m, y m, yaw rad)."""
        first = bisect.bisect_left(self.capture_t, since_s - 1e-9)  # capture times ascend: only those since
        # and so do their arrival times (capture time + delay): those that have arrived come before ``last``
        last = bisect.bisect_right(self.capture_t, now_s + 1e-9, lo=first, key=self._arrival_s)
        kept = [k for k in range(first, last) if self.arrived[k]]
        return np.array([self.capture_t[k] for k in kept]), np.array([self.pose[k] for k in kept]).reshape(-1, 3)

    def _arrival_s(self, capture_t: float) -> float:
        """When a sample captured at ``capture_t`` (s) arrives, if it does (s)."""
        return capture_t + self.settings.delay_s

    def statistics(self) -> dict:
        return {"captured": len(self.capture_t), "lost": int(len(self.arrived) - sum(self.arrived))}
