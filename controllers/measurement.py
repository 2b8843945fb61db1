"""What the controllers may know of the robot, as a real robot would give it: the actuation side (reset, a
joint reference, advance, the clock) and the measurement side (time-stamped pose samples, with whatever
latency and losses they carry). The simulator's truth stays behind these (docs/design.md §6)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from twin.joint_motion import JointReference


class Actuation(Protocol):
    """The robot's joints: put it at rest in a shape, track a reference, let time pass."""

    def reset(self, pose=(0.0, 0.0, 0.0), shape=(0.0, 0.0), velocity=(0.0, 0.0, 0.0)) -> None: ...

    def set_reference(self, reference: JointReference, t0: float | None = None) -> None: ...

    def advance(self, duration_s: float) -> None: ...

    def time_s(self) -> float: ...


class PoseMeasurements(Protocol):
    """Pose samples of the float (x m, y m, yaw rad) stamped with their capture time, as a motion-capture
    receiver gets them."""

    def poll(self, now_s: float) -> None:
        """Take in every sample that has arrived by ``now_s`` (the receiver reads its link)."""

    def received(self, now_s: float, since_s: float = -np.inf) -> tuple[np.ndarray, np.ndarray]:
        """The samples captured at or after ``since_s`` that had arrived by ``now_s``: capture times (s) and
        poses (n, 3)."""
        ...

    def complete_until_s(self, now_s: float) -> float:
        """The capture time before which every sample that will ever arrive had arrived by ``now_s`` (a
        receiver knows it from the newest frame's stamp: frames arrive in order)."""
        ...
