"""What an environment's policy sees of the float: the simulated motion capture (twin.mocap: its rate, delay,
noise and loss) read through the controllers' measurement boundary (controllers.measurement), with the newest
sample's pose, a velocity from the two newest samples, its age, and the mean of a recent window of samples."""

from __future__ import annotations

import numpy as np

from controllers.measurement import PoseMeasurements
from twin.mocap import MotionCapture
from twin.params import Mocap
from twin.se2 import wrap


class MocapFeed:
    """The motion capture of one episode: fed the plant's true pose at every control step's end (captured at
    its own rate, by linear interpolation between the step ends: exact where a capture time is a step's end,
    as at the default 0.1 s step and 10 Hz), read only as a receiver would (:class:`PoseMeasurements`)."""

    def __init__(self, settings: Mocap, start_pose: np.ndarray):
        self.capture = MotionCapture(settings)
        self.receiver: PoseMeasurements = self.capture
        self.start_pose = np.asarray(start_pose, dtype=float)
        self._times = [-np.inf, -np.inf]  # the two newest samples received so far: capture times (s) and poses
        self._poses = [self.start_pose, self.start_pose]
        self._newest: tuple[float, np.ndarray, np.ndarray] = (-np.inf, self.start_pose, np.zeros(3))

    def feed(self, t0: float, pose0: np.ndarray, t1: float, pose1: np.ndarray) -> None:
        """The truth over one control step, from its start (t0 s, pose0) to its end (t1 s, pose1), and the
        samples that have arrived by its end taken in (frames arrive in the order they were captured)."""
        self.capture.observe(np.array((t0, t1)), np.array((pose0, pose1)))
        t, pose = self.receiver.received(t1, since_s=self._times[-1] + 1e-6)
        if len(t) == 0:
            return
        for k in range(max(0, len(t) - 2), len(t)):
            self._times, self._poses = [self._times[-1], float(t[k])], [self._poses[-1], pose[k]]
        (c0, c1), (p0, p1) = self._times, self._poses
        if c0 == -np.inf:
            self._newest = (c1, p1, np.zeros(3))
            return
        step = p1 - p0
        step[2] = wrap(step[2])
        self._newest = (c1, p1, step / (c1 - c0))

    def newest(self) -> tuple[float, np.ndarray, np.ndarray]:
        """The newest sample received: its capture time (s; -inf before the first), its pose (x m, y m, yaw
        rad; the start pose, where the swimmer was put, before the first) and the velocity from it and the
        one before (m/s, m/s, rad/s; zero before two have arrived). Read, not to be written into."""
        return self._newest

    def window_mean(self, now_s: float, window_s: float) -> np.ndarray:
        """The mean position (x, y, m) of the samples captured within ``window_s`` up to the newest received by
        ``now_s`` (a cycle's window averages a gait's wobble away); the start position before the first."""
        t, pose = self.receiver.received(now_s, since_s=self._times[-1] - window_s + 1e-9)
        return pose[:, :2].mean(axis=0) if len(t) else self.start_pose[:2].copy()
