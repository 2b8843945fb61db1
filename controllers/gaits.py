"""Gaits (motion primitives) in shape space (alpha1 = rear joint, alpha2 = front joint), vectorised in time."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from twin.errors import ConfigError
from twin.shape_space import check_gait_shape, commandable_limit


@njit(cache=True)
def _polygon(t, t_edge, corners, edges, smooth):
    """Joint angle, velocity and acceleration on a closed polygon, (n,2) each; edge profile linear, or
    smooth s(u) = (1 - cos pi u)/2 with finite acceleration."""
    n = t.shape[0]
    period = t_edge[-1]
    alpha, alpha_dot, alpha_ddot = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    for i in range(n):
        phase = t[i] % period
        k = min(max(np.searchsorted(t_edge, phase, side="right") - 1, 0), corners.shape[0] - 1)
        dt = t_edge[k + 1] - t_edge[k]
        u = (phase - t_edge[k]) / dt
        if smooth:
            s, ds, dds = (
                (1 - math.cos(math.pi * u)) / 2,
                math.pi / 2 * math.sin(math.pi * u),
                math.pi**2 / 2 * math.cos(math.pi * u),
            )
        else:
            s, ds, dds = u, 1.0, 0.0
        for j in range(2):
            alpha[i, j] = corners[k, j] + edges[k, j] * s
            alpha_dot[i, j] = edges[k, j] * ds / dt
            alpha_ddot[i, j] = edges[k, j] * dds / dt**2
    return alpha, alpha_dot, alpha_ddot


@dataclass(frozen=True)
class PolygonGait:
    """A closed polygon in shape space traversed once per period at constant speed along the perimeter."""

    corners: np.ndarray  # (n, 2) rad, traversal order, closing back to corners[0]
    period_s: float
    profile: str = "linear"
    _edges: np.ndarray = field(init=False, repr=False, compare=False)  # (n, 2) rad, corner to next corner
    _t_edge: np.ndarray = field(init=False, repr=False, compare=False)  # (n + 1,) s, when each edge starts

    def __post_init__(self):
        object.__setattr__(self, "corners", np.ascontiguousarray(self.corners, dtype=float))
        edges = np.roll(self.corners, -1, axis=0) - self.corners
        lengths = np.linalg.norm(edges, axis=1)
        object.__setattr__(self, "_edges", edges)
        object.__setattr__(self, "_t_edge", np.concatenate([[0.0], np.cumsum(lengths)]) / lengths.sum() * self.period_s)

    @property
    def start(self) -> np.ndarray:
        return self.corners[0].copy()

    @property
    def breakpoints(self) -> np.ndarray:
        """Times in [0, T) where the joint velocity or acceleration jumps (the corners)."""
        return self._t_edge[:-1].copy()

    def __call__(self, t):
        """alpha, alpha_dot, alpha_ddot, each of shape t.shape + (2,), in rad, rad/s, rad/s^2."""
        t = np.asarray(t, dtype=float)
        alpha, alpha_dot, alpha_ddot = _polygon(
            t.reshape(-1), self._t_edge, self.corners, self._edges, self.profile == "smooth"
        )
        shape = t.shape + (2,)
        return alpha.reshape(shape), alpha_dot.reshape(shape), alpha_ddot.reshape(shape)


@dataclass(frozen=True)
class EllipseGait:
    """alpha = (A cos phi, r A sin phi), phi = +-2 pi t / T; smooth, no corners."""

    amplitude_rad: float
    ratio: float
    period_s: float
    sense: float = 1.0  # +1 counter-clockwise, -1 clockwise

    @property
    def start(self) -> np.ndarray:
        return np.array([self.amplitude_rad, 0.0])

    @property
    def breakpoints(self) -> np.ndarray:
        return np.array([0.0])

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        w = self.sense * 2 * math.pi / self.period_s
        amp = np.array([self.amplitude_rad, self.ratio * self.amplitude_rad])
        c, s = np.cos(w * t)[..., None], np.sin(w * t)[..., None]
        phase_pos = np.concatenate([c, s], axis=-1)
        phase_vel = np.concatenate([-s, c], axis=-1)
        return amp * phase_pos, amp * w * phase_vel, -amp * w**2 * phase_pos


def square_corners(a: float) -> np.ndarray:
    """Counter-clockwise square of half-side a: one joint moves per edge."""
    return np.array([[a, a], [-a, a], [-a, -a], [a, -a]])


def bisquare_corners(a: float) -> np.ndarray:
    """Figure-eight of two squares touching at the origin: quadrant I counter-clockwise, III clockwise."""
    return np.array([[0, 0], [a, 0], [a, a], [0, a], [0, 0], [0, -a], [-a, -a], [-a, 0]], dtype=float)


def reverse(corners: np.ndarray) -> np.ndarray:
    """The same closed polygon traversed the other way, from the same start corner."""
    return np.concatenate([corners[:1], corners[:0:-1]])


def make_gait(
    kind: str,
    amplitude_rad: float,
    period_s: float,
    direction: str = "ccw",
    profile: str = "linear",
    corners=(),
    ellipse_ratio: float = 1.0,
    joint_limit_rad: float = math.pi / 2,
):
    """Build a gait and check it against the joint range; bad input raises a one-line ConfigError."""
    check_gait_shape(kind, amplitude_rad, corners, ellipse_ratio, joint_limit_rad)
    if kind == "circle":
        return EllipseGait(amplitude_rad, ellipse_ratio, period_s, 1.0 if direction == "ccw" else -1.0)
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
