"""Gaits (motion primitives) in shape space (alpha1 = rear joint, alpha2 = front joint), vectorised in time."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.shape_space import check_gait_shape, commandable_limit
from twin.errors import ConfigError
from twin.joint_motion import JointMotion


@dataclass(frozen=True)
class PolygonGait:
    """A closed polygon in shape space traversed once per period at constant speed along the perimeter; each
    edge's profile linear, or smooth s(u) = (1 - cos pi u)/2 with finite acceleration."""

    corners: np.ndarray  # (n, 2) rad, traversal order, closing back to corners[0]
    period_s: float
    profile: str = "linear"
    motion: JointMotion = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "corners", np.ascontiguousarray(self.corners, dtype=float))
        edges = np.roll(self.corners, -1, axis=0) - self.corners
        lengths = np.linalg.norm(edges, axis=1)
        starts = np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum() * self.period_s
        n, duration = len(edges), np.diff(starts)
        poly, harmonic, omega = np.zeros((n, 4, 2)), np.zeros((n, 1, 2, 2)), np.zeros((n, 1))
        if self.profile == "smooth":
            poly[:, 0], harmonic[:, 0, 0], omega[:, 0] = self.corners + edges / 2, -edges / 2, math.pi / duration
        else:
            poly[:, 0], poly[:, 1] = self.corners, edges / duration[:, None]
        object.__setattr__(self, "motion", JointMotion(starts, poly, harmonic, omega))

    @property
    def start(self) -> np.ndarray:
        return self.corners[0].copy()

    @property
    def breakpoints(self) -> np.ndarray:
        """Times in [0, T) where the joint velocity or acceleration jumps (the corners)."""
        return self.motion.starts[:-1].copy()

    def __call__(self, t):
        """alpha, alpha_dot, alpha_ddot, each of shape t.shape + (2,), in rad, rad/s, rad/s^2."""
        return self.motion(t)


@dataclass(frozen=True)
class EllipseGait:
    """alpha = (A cos phi, r A sin phi), phi = +-2 pi t / T; smooth, no corners."""

    amplitude_rad: float
    ratio: float
    period_s: float
    sense: float = 1.0  # +1 counter-clockwise, -1 clockwise
    motion: JointMotion = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        harmonic = np.array([[[[self.amplitude_rad, 0.0], [0.0, self.ratio * self.amplitude_rad]]]])
        omega = self.sense * 2 * math.pi / self.period_s
        motion = JointMotion([0.0, self.period_s], np.zeros((1, 4, 2)), harmonic, [[omega]])
        object.__setattr__(self, "motion", motion)

    @property
    def start(self) -> np.ndarray:
        return np.array([self.amplitude_rad, 0.0])

    @property
    def breakpoints(self) -> np.ndarray:
        return np.array([0.0])

    def __call__(self, t):
        return self.motion(t)


@dataclass(frozen=True)
class FourierGait:
    """alpha(t) = c_0 + sum_{n=1..H} (c_{2n-1} cos n phi + c_{2n} sin n phi), phi = +-2 pi t / T: any closed
    loop in shape space, smooth; ``coefficients`` (2H + 1, 2) rad, one column per joint."""

    coefficients: np.ndarray
    period_s: float
    sense: float = 1.0  # +1 counter-clockwise (as written), -1 the same loop traversed backwards
    motion: JointMotion = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        c = np.ascontiguousarray(self.coefficients, dtype=float).reshape(-1, 2)
        object.__setattr__(self, "coefficients", c)
        harmonics = (len(c) - 1) // 2
        poly = np.zeros((1, 4, 2))
        poly[0, 0] = c[0]
        harmonic = np.stack([c[1::2], c[2::2]], axis=1)[None]  # (1, H, 2, 2): cos, sin per harmonic
        omega = self.sense * 2 * math.pi / self.period_s * np.arange(1, harmonics + 1)[None]
        object.__setattr__(self, "motion", JointMotion([0.0, self.period_s], poly, harmonic, omega))

    @property
    def start(self) -> np.ndarray:
        return self.coefficients[0] + self.coefficients[1::2].sum(axis=0)

    @property
    def breakpoints(self) -> np.ndarray:
        return np.array([0.0])

    def __call__(self, t):
        return self.motion(t)


def started_later(rows: np.ndarray, phase_rad: float) -> np.ndarray:
    """Fourier rows ((2H + 1, 2), as FourierGait's) of the same loop started ``phase_rad`` of the period later:
    alpha(t) -> alpha(t + phase T / 2 pi)."""
    out = np.array(rows, dtype=float)
    for n in range(1, (len(out) - 1) // 2 + 1):
        c, s = out[2 * n - 1].copy(), out[2 * n].copy()
        out[2 * n - 1] = c * np.cos(n * phase_rad) + s * np.sin(n * phase_rad)
        out[2 * n] = s * np.cos(n * phase_rad) - c * np.sin(n * phase_rad)
    return out


ANCHOR_PULL_SHARE = 0.2  # of an AnchoredLoop's period, at either end, over which it is pulled onto its anchor
ANCHOR_PHASES = 3600  # the phases of a loop searched for its point nearest the anchor: a tenth of a degree apart


@dataclass(frozen=True)
class AnchoredLoop:
    """A Fourier loop (``coefficients`` as FourierGait's, counter-clockwise as written) that starts and ends at the
    shape ``anchor``: started at its point nearest the anchor, and pulled onto it by that point's offset, fading
    linearly to nothing over the first ANCHOR_PULL_SHARE of the period and back over the last, so that it chains with
    any gait through the anchor. The same loop in between; smooth but where the pull starts and ends."""

    coefficients: np.ndarray
    anchor: np.ndarray
    period_s: float
    motion: JointMotion = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        c = np.ascontiguousarray(self.coefficients, dtype=float).reshape(-1, 2)
        anchor = np.asarray(self.anchor, dtype=float)
        object.__setattr__(self, "coefficients", c)
        object.__setattr__(self, "anchor", anchor)
        phases = np.arange(ANCHOR_PHASES) * 2 * math.pi / ANCHOR_PHASES
        points = FourierGait(c, 2 * math.pi)(phases)[0]  # the loop at each phase
        rows = started_later(c, float(phases[np.argmin(np.linalg.norm(points - anchor, axis=1))]))
        offset = anchor - FourierGait(rows, self.period_s).start
        period, pull = self.period_s, ANCHOR_PULL_SHARE * self.period_s
        starts = np.array([0.0, pull, period - pull, period])
        harmonics = (len(rows) - 1) // 2
        poly, harmonic = np.zeros((3, 4, 2)), np.zeros((3, harmonics, 2, 2))
        for k, t0 in enumerate(starts[:-1]):  # each piece's series from its own start
            piece = started_later(rows, 2 * math.pi * t0 / period)
            poly[k, 0], harmonic[k, :, 0], harmonic[k, :, 1] = piece[0], piece[1::2], piece[2::2]
        poly[0, 0] += offset
        poly[0, 1], poly[2, 1] = -offset / pull, offset / pull  # the pull fades out, then back in
        omega = np.tile(2 * math.pi / period * np.arange(1, harmonics + 1), (3, 1))
        object.__setattr__(self, "motion", JointMotion(starts, poly, harmonic, omega))

    @property
    def start(self) -> np.ndarray:
        return self.anchor.copy()

    @property
    def breakpoints(self) -> np.ndarray:
        return self.motion.starts[:-1].copy()

    def __call__(self, t):
        return self.motion(t)


def square_corners(a: float) -> np.ndarray:
    """Counter-clockwise square of half-side a: one joint moves per edge."""
    return np.array([[a, a], [-a, a], [-a, -a], [a, -a]])


def bisquare_corners(a: float) -> np.ndarray:
    """Figure-eight of two squares touching at the origin: quadrant I counter-clockwise, III clockwise."""
    return np.array([[0, 0], [a, 0], [a, a], [0, a], [0, 0], [0, -a], [-a, -a], [-a, 0]], dtype=float)


def reverse(corners: np.ndarray) -> np.ndarray:
    """The same closed polygon traversed the other way, from the same start corner."""
    return np.concatenate([corners[:1], corners[:0:-1]])


# the parameters (beside the period, the direction and the profile) each gait kind reads in make_gait
SHAPE_PARAMETERS = {
    "square": ("amplitude_rad",),
    "bisquare": ("amplitude_rad",),
    "circle": ("amplitude_rad", "ellipse_ratio"),
    "polygon": ("corners",),
    "fourier": ("fourier",),
}


def make_gait(
    kind: str,
    amplitude_rad: float,
    period_s: float,
    direction: str = "ccw",
    profile: str = "linear",
    corners=(),
    ellipse_ratio: float = 1.0,
    joint_limit_rad: float = math.pi / 2,
    fourier=(),
):
    """Build a gait and check it against the joint range; bad input raises a one-line ConfigError."""
    check_gait_shape(kind, amplitude_rad, corners, ellipse_ratio, joint_limit_rad, fourier)
    sense = 1.0 if direction == "ccw" else -1.0
    if kind == "circle":
        return EllipseGait(amplitude_rad, ellipse_ratio, period_s, sense)
    if kind == "fourier":
        return FourierGait(np.asarray(fourier, dtype=float), period_s, sense)
    if kind == "polygon":
        pts = np.asarray(corners, dtype=float).reshape(-1, 2)
    else:
        pts = square_corners(amplitude_rad) if kind == "square" else bisquare_corners(amplitude_rad)
    return PolygonGait(reverse(pts) if direction == "cw" else pts, period_s, profile)


def gait_from_params(params, **changes):
    """The gait described by ``params.gait`` (fields may be replaced by keyword)."""
    g = params.gait
    spec = dict(
        kind=g.kind,
        amplitude_rad=g.amplitude_rad,
        period_s=g.period_s,
        direction=g.direction,
        profile=g.profile,
        corners=g.corners,
        ellipse_ratio=g.ellipse_ratio,
        fourier=g.fourier,
    )
    spec.update(changes)
    return make_gait(joint_limit_rad=commandable_limit(params), **spec)


def parse_corners(text: str) -> tuple:
    """Parse ``"a1,a2;a1,a2;..."`` (radians) into corner pairs."""
    try:
        pairs = tuple(tuple(float(v) for v in item.split(",")) for item in text.strip().strip(";").split(";"))
    except ValueError:
        raise ConfigError(f"--corners {text!r}: expected 'a1,a2;a1,a2;...' in rad") from None
    if any(len(p) != 2 for p in pairs):
        raise ConfigError(f"--corners {text!r}: each corner needs exactly two angles 'a1,a2'")
    return pairs
