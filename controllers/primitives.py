"""The follower's motion primitives: the square that translates and the two senses of the bi-square that
rotate, all starting and ending at the shape (A, A); or, to steer, the square entered at its corner (-A, A) and
the steering family through that corner. Each is characterised on the plant beforehand (by the application,
which may read the plant's truth, as a tank's tracker would) and given its role here."""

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
    def end_yaw_from_centre_rad(self) -> float:
        """The yaw at the cycle's end less the centred cycle-mean yaw then (rad): the cycle mean's yaw lags the
        start's by its mean over the cycle, and the centred one has turned half the cycle's net rotation on."""
        return float(self.net[2] / 2 - self.mean_pose[2])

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


# The steering family (docs/design.md §7.6): rectangles that keep the square's corner (-A, A) and one joint's full
# range and narrow the other's by these fractions of it. A loop's turn per cycle grows with its centre's offset
# along the shape space's diagonal, so narrowing the rear joint's range turns one way and the front's the other,
# at nearly the square's speed. Every member starts and ends at that corner, as the straight square entered there
# does, so the follower may change gait at any cycle's end. Of the square's corners, this one's course is nearest
# the central link's heading (58 degrees off it on the twin; (A, -A)'s is 63 degrees the other way, (A, A)'s 15
# but there every member turns the same way).
STEERING_NARROWING = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5)
STEERING_JOINTS = ("rear", "front")  # the joint whose range a member narrows: alpha1, alpha2
STEERING_PREFIX = "narrow_"  # a member's name: narrow_<joint>_<fraction>
ROTATION_PREFIX = "rotate_"  # the rotation primitives' names: rotate_left, rotate_right


def steering_gaits(amplitude_rad: float, period_s: float, forward_cw: bool) -> dict[str, PolygonGait]:
    """The straight square entered at its corner (-A, A) and the steering family, in the sense that swims forward
    (``forward_cw``: the square's clockwise sense does), by name: ``straight`` and ``narrow_<joint>_<fraction>``."""
    a = amplitude_rad
    gaits = {"straight": np.array([[-a, a], [-a, -a], [a, -a], [a, a]])}  # counter-clockwise from (-a, a)
    for joint in STEERING_JOINTS:
        for fraction in STEERING_NARROWING:
            x1, y0 = (a - 2 * a * fraction, -a) if joint == "rear" else (a, -a + 2 * a * fraction)
            gaits[f"{STEERING_PREFIX}{joint}_{fraction:.2f}"] = np.array([[-a, a], [-a, y0], [x1, y0], [x1, a]])
    return {name: PolygonGait(reverse(c) if forward_cw else c, period_s) for name, c in gaits.items()}


def corner_rotations(amplitude_rad: float, period_s: float) -> dict[str, PolygonGait]:
    """Both senses of the bi-square entered from the steering family's corner (-A, A): along the front joint's
    edge to (-A, -A), where the figure-eight passes, the figure-eight, and back. The spur, there and
    back, encloses nothing; it lengthens the loop by half, so its period is 1.5 ``period_s`` (the bi-square's
    joint speeds). Named ``corner_a`` and ``corner_b``; the way each turns is measured."""
    a = amplitude_rad
    eight = np.roll(bisquare_corners(a), -6, axis=0)  # the figure-eight entered at (-a, -a)
    loop = np.concatenate([[[-a, a]], eight, [[-a, -a]]])
    return {"corner_a": PolygonGait(loop, 1.5 * period_s), "corner_b": PolygonGait(reverse(loop), 1.5 * period_s)}


def characterisation_time_s(amplitude_rad: float, period_s: float, correction: str = "rotate") -> float:
    """Simulated time (s) spent characterising every candidate gait before a run: the squares and bi-squares to
    rotate; to steer, both senses of the straight square, the rest of the family in the forward one and the
    rotations from its corner (purcell_twin.runs.characterisation.library)."""
    if correction != "steer":
        return len(candidate_gaits(amplitude_rad, period_s)) * CHARACTERISATION_CYCLES * period_s
    gaits = [
        *steering_gaits(amplitude_rad, period_s, True).values(),
        *corner_rotations(amplitude_rad, period_s).values(),
    ]
    return (period_s + sum(g.period_s for g in gaits)) * CHARACTERISATION_CYCLES


def forward_square(measured: dict[str, Primitive]) -> str:
    """The square's sense that moves forward (+x of the body), by its name in ``candidate_gaits``."""
    return max(("square_ccw", "square_cw"), key=lambda n: measured[n].net[0])


def assign_roles(measured: dict[str, Primitive]) -> dict[str, Primitive]:
    """The follower's library from the candidate gaits as measured (``candidate_gaits``' names): the square
    sense that moves forward (+x of the body) and the bi-square senses by the way they turn."""
    forward = forward_square(measured)
    left = max(("bisquare_a", "bisquare_b"), key=lambda n: measured[n].net[2])
    right = "bisquare_b" if left == "bisquare_a" else "bisquare_a"
    return {
        role: dataclasses.replace(measured[n], name=role)
        for role, n in (("translate", forward), ("rotate_left", left), ("rotate_right", right))
    }
