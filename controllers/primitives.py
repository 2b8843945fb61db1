"""The follower's motion primitives: the square that translates and the two senses of the bi-square that
rotate, all starting and ending at the shape (A, A); or, to steer, the square, the steering family and two
loops that turn nearly on the spot, all entered at the midpoint (-A, 0) of one of the square's edges. Each is
characterised on the plant beforehand (by the application, which may read the plant's truth, as a tank's tracker
would) and given its role here."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from controllers.gaits import AnchoredLoop, PolygonGait, bisquare_corners, make_gait, reverse
from twin.joint_motion import JointReference
from twin.se2 import compose, relative

CHARACTERISATION_CYCLES = 2  # the last of these (steady, not started from rest) is the primitive's profile


@dataclass(frozen=True)
class Primitive:
    """A gait run whole, and its measured motion over one steady cycle in the body frame at its start."""

    name: str  # translate, rotate_left (theta increases), rotate_right
    gait: JointReference
    profile_t: np.ndarray  # (m,) s, 0 .. period
    profile: np.ndarray  # (m, 3) body-frame dx (m), dy (m), dtheta (rad) since the cycle's start
    # (profile_t, profile), as above (s; m, m, rad), of a cycle run after CHARACTERISATION_CYCLES of another primitive,
    # by that one's name
    after_profiles: Mapping[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False, compare=False)

    def after(self, previous: str | None) -> Primitive:
        """This primitive as it runs after the primitive named ``previous``: with the profile measured after that
        one where it was characterised, else the steady one. The swimmer's momentum carries one cycle's motion into
        the next, so a gait's cycle depends on the gait before it (docs/design.md §7.6)."""
        measured = self.after_profiles.get(previous) if previous is not None else None
        if measured is None:
            return self
        profile_t, profile = measured
        return dataclasses.replace(self, profile_t=profile_t, profile=profile, after_profiles={})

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

    def mean_step_to(self, following: Primitive) -> np.ndarray:
        """Where the cycle mean of ``following``, run next, lies in the frame of this one's: back from this cycle's
        mean to its start, on by its net motion, then ``following``'s mean pose from its start (x m, y m, yaw rad).
        Unlike two half steps this holds between gaits whose mean poses differ (docs/design.md §7.6)."""
        return compose(compose(relative(self.mean_pose, np.zeros(3)), self.net), following.mean_pose)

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


# The steering family (docs/design.md §7.6): loops through the midpoint (-A, 0) of the square's edge where the rear
# joint is at -A. Each keeps the rear joint's full range and narrows the front joint's from its upper or its lower end
# by these fractions of it. A loop's turn per cycle grows with its centre's offset along the shape space's diagonal,
# so the two ends turn opposite ways; narrowing the front joint, unlike the rear, hardly moves the course (within 7
# degrees on the twin, against 22-54 degrees for the rear), so a member turns without swimming sideways. Every member
# starts and ends at that midpoint, as the straight square entered there does, and the bi-square passes through it, so
# the follower may change gait at any cycle's end.
STEERING_NARROWING = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5)
STEERING_PREFIX = "narrow_"  # a member's name: narrow_<end>_<fraction>, the end (upper, lower) of the range given up
ROTATION_PREFIX = "rotate_"  # the rotation primitives' names: rotate_left, rotate_right


def steering_anchor(amplitude_rad: float) -> np.ndarray:
    """The shape every steering gait starts and ends in: the rear joint at -A, the front joint straight (rad)."""
    return np.array([-amplitude_rad, 0.0])


def steering_gaits(amplitude_rad: float, period_s: float, forward_sense: str) -> dict[str, PolygonGait]:
    """The straight square entered at :func:`steering_anchor` and the steering family, in the sense that swims
    forward (``forward_sense``, "a" or "b", as :func:`steering_senses` names them), by name: ``straight`` and
    ``narrow_<end>_<fraction>``."""
    return {name: gaits[forward_sense] for name, gaits in _steering_loops(amplitude_rad, period_s).items()}


def steering_senses(amplitude_rad: float, period_s: float) -> dict[str, PolygonGait]:
    """Both senses of the straight square entered at :func:`steering_anchor`, named ``a`` (from the anchor toward
    the front joint's lower end) and ``b``."""
    return _steering_loops(amplitude_rad, period_s)["straight"]


def _steering_loops(amplitude_rad: float, period_s: float) -> dict[str, dict[str, PolygonGait]]:
    """Every steering gait in both senses: the rectangle of the rear joint's full range and the front joint's
    kept range (y0, y1), entered at the anchor on its edge at -A (a corner of it when the anchor is one)."""
    a = amplitude_rad
    ranges = {"straight": (-a, a)}
    for fraction in STEERING_NARROWING:
        ranges[f"{STEERING_PREFIX}upper_{fraction:.2f}"] = (-a, a - 2 * a * fraction)
        ranges[f"{STEERING_PREFIX}lower_{fraction:.2f}"] = (-a + 2 * a * fraction, a)
    loops = {}
    for name, (y0, y1) in ranges.items():
        corners = np.array([[-a, 0.0], [-a, y0], [a, y0], [a, y1], [-a, y1]])
        corners = corners[np.r_[True, np.any(np.diff(corners, axis=0) != 0, axis=1)]]  # no edge of zero length
        if np.array_equal(corners[-1], corners[0]):  # the anchor is a corner of the loop: it closes there
            corners = corners[:-1]
        loops[name] = {"a": PolygonGait(corners, period_s), "b": PolygonGait(reverse(corners), period_s)}
    return loops


ANCHOR_TURNS = ("turn_left", "turn_right")  # steering's rotations on the spot, before their roles are measured


def anchor_rotations(amplitude_rad: float, period_s: float, loops) -> dict[str, AnchoredLoop]:
    """Steering's rotations on the spot: the two loops ``loops`` (Fourier rows, follow.turn_left_fourier and
    follow.turn_right_fourier) entered at :func:`steering_anchor`, named as ANCHOR_TURNS; which turns which way is
    measured when they are characterised."""
    anchor = steering_anchor(amplitude_rad)
    return {
        name: AnchoredLoop(np.asarray(rows, dtype=float), anchor, period_s)
        for name, rows in zip(ANCHOR_TURNS, loops, strict=True)
    }


def characterisation_time_s(amplitude_rad: float, period_s: float, correction: str = "rotate") -> float:
    """Simulated time (s) spent characterising every candidate gait before a run: the squares and bi-squares to
    rotate; to steer, both senses of the straight square, the rest of the family in the forward one and the
    rotations from its anchor, then each of those primitives after each (Primitive.after), all of one period
    (purcell_twin.runs.characterisation.library)."""
    if correction != "steer":
        return len(candidate_gaits(amplitude_rad, period_s)) * CHARACTERISATION_CYCLES * period_s
    primitives = len(steering_gaits(amplitude_rad, period_s, "a")) + len(ANCHOR_TURNS)
    cycles = (1 + primitives) * CHARACTERISATION_CYCLES + primitives**2 * (CHARACTERISATION_CYCLES + 1)
    return cycles * period_s


def forward_sense(measured: dict[str, Primitive], senses: tuple[str, ...]) -> str:
    """Of the senses of a gait (their names in ``measured``), the one that moves forward (+x of the body)."""
    return max(senses, key=lambda n: measured[n].net[0])


def assign_roles(
    measured: dict[str, Primitive],
    squares: tuple[str, str] = ("square_ccw", "square_cw"),
    rotations: tuple[str, str] = ("bisquare_a", "bisquare_b"),
) -> dict[str, Primitive]:
    """The follower's translation and rotations from gaits as measured (by default ``candidate_gaits``' names):
    of the square's two senses (``squares``) the one that moves forward (+x of the body), and the two rotations
    (``rotations``) by the way they turn."""
    forward = forward_sense(measured, squares)
    left = max(rotations, key=lambda n: measured[n].net[2])
    right = next(n for n in rotations if n != left)
    return {
        role: dataclasses.replace(measured[n], name=role)
        for role, n in (("translate", forward), ("rotate_left", left), ("rotate_right", right))
    }
