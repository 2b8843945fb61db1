"""The follower's motion primitives: the square that translates and the two senses of the bi-square that
rotate, all starting and ending at the shape (A, A); each is characterised on the plant beforehand (by the
application, which may read the plant's truth, as a tank's tracker would) and given its role here."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from controllers.gaits import PolygonGait, bisquare_corners, make_gait, reverse
from twin.se2 import relative

CHARACTERISATION_CYCLES = 2  # the last of these (steady, not started from rest) is the primitive's profile


@dataclass(frozen=True)
class Primitive:
    """A gait run whole, and its measured motion over one steady cycle in the body frame at its start."""

    name: str  # translate, rotate_left (theta increases), rotate_right
    gait: PolygonGait
    profile_t: np.ndarray  # (m,) s, 0 .. period
    profile: np.ndarray  # (m, 3) body-frame dx (m), dy (m), dtheta (rad) since the cycle's start

    @property
    def period_s(self) -> float:
        return self.gait.period_s

    @property
    def net(self) -> np.ndarray:
        """Body-frame (dx, dy, dtheta) of one cycle."""
        return self.profile[-1]

    @property
    def mean_pose(self) -> np.ndarray:
        """The cycle-mean pose (the centre of the wobble) relative to the pose at the cycle's start: the
        time-averages of the body-frame dx (m), dy (m) and dtheta (rad) over one cycle."""
        return np.trapezoid(self.profile, self.profile_t, axis=0) / self.period_s

    @property
    def half_step(self) -> np.ndarray:
        """How far the cycle-mean pose moves in half a cycle, in the frame of the cycle-mean pose: the
        centred one-cycle average half a cycle later (at the cycle's end) is ``compose(mean, half_step)``."""
        yaw = self.mean_pose[2]
        c, s = np.cos(yaw), np.sin(yaw)
        dx, dy, dtheta = self.net / 2
        return np.array([c * dx + s * dy, -s * dx + c * dy, dtheta])

    @property
    def course_rad(self) -> float:
        """Direction of the cycle-mean motion relative to the cycle-mean yaw."""
        return math.atan2(self.half_step[1], self.half_step[0])

    def wobble(self, phase_s: np.ndarray) -> np.ndarray:
        """Pose at phases within the cycle relative to the cycle-mean pose, (n, 3)."""
        return relative(self.mean_pose, self.at(phase_s))

    def at(self, phase_s: np.ndarray) -> np.ndarray:
        """The profile interpolated at phases within the cycle, (n, 3)."""
        return np.stack([np.interp(phase_s, self.profile_t, self.profile[:, k]) for k in range(3)], axis=1)

    def summary(self) -> dict:
        dx, dy, dth = self.net
        return {"dx_m": float(dx), "dy_m": float(dy), "dtheta_rad": float(dth)}


def candidate_gaits(amplitude_rad: float, period_s: float) -> dict[str, PolygonGait]:
    """Both senses of the square and of the bi-square, all starting at (A, A)."""
    rotation = np.roll(bisquare_corners(amplitude_rad), -2, axis=0)  # the figure-eight entered at (A, A)
    return {
        "square_ccw": make_gait("square", amplitude_rad, period_s, "ccw"),
        "square_cw": make_gait("square", amplitude_rad, period_s, "cw"),
        "bisquare_a": PolygonGait(rotation, period_s),
        "bisquare_b": PolygonGait(reverse(rotation), period_s),
    }


def characterisation_time_s(amplitude_rad: float, period_s: float) -> float:
    """Simulated time (s) spent characterising every candidate gait before a run."""
    return len(candidate_gaits(amplitude_rad, period_s)) * CHARACTERISATION_CYCLES * period_s


def assign_roles(measured: dict[str, Primitive]) -> dict[str, Primitive]:
    """The follower's library from the candidate gaits as measured (``candidate_gaits``' names): the square
    sense that moves forward (+x of the body) and the bi-square senses by the way they turn."""
    forward = max(("square_ccw", "square_cw"), key=lambda n: measured[n].net[0])
    left = max(("bisquare_a", "bisquare_b"), key=lambda n: measured[n].net[2])
    right = "bisquare_b" if left == "bisquare_a" else "bisquare_a"
    return {
        role: dataclasses.replace(measured[n], name=role)
        for role, n in (("translate", forward), ("rotate_left", left), ("rotate_right", right))
    }
