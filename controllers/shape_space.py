"""The shapes a gait may command: the mechanism's joint range less the links' zero offsets, and the checks
of a gait's corners, amplitude or Fourier coefficients against it (from the parameters alone)."""

from __future__ import annotations

import math

import numpy as np

from twin.errors import ConfigError

PEAK_SAMPLES_PER_HARMONIC = 64  # phase samples per harmonic before the largest is refined


def fourier_angle(coefficients: np.ndarray, joint: int, phase_rad):
    """Joint ``joint``'s angle (rad) of the Fourier series ``coefficients`` ((2H + 1, 2): mean, then cos n,
    sin n for n = 1..H) at ``phase_rad``."""
    phase = np.asarray(phase_rad, dtype=float)
    c = coefficients[:, joint]
    n = np.arange(1, (len(c) - 1) // 2 + 1)
    angles = np.multiply.outer(phase, n)
    return c[0] + np.cos(angles) @ c[1::2] + np.sin(angles) @ c[2::2]


WINDING_SAMPLES = 360  # of the loop, at most: its points a degree of phase apart
WINDING_GRID = 25  # test points per side of the loop's bounding box (a region narrower than 1/24 of it is missed)


def largest_winding(alpha: np.ndarray) -> int:
    """The most times a closed loop in shape space winds around any point it encloses: the largest |winding
    number| of a grid of points over its bounding box, from the loop's samples ``alpha`` ((N, 2) rad, evenly over
    the period). 1 for a loop traversed once, and for a figure-eight; 2 inside a loop traversed twice, or inside an
    inner loop of the same sense (which a curl of the other sense elsewhere cannot hide)."""
    alpha = alpha[:: max(1, len(alpha) // WINDING_SAMPLES)]
    low, high = alpha.min(axis=0), alpha.max(axis=0)
    grid = np.stack(np.meshgrid(*(np.linspace(a, b, WINDING_GRID) for a, b in zip(low, high))), axis=-1).reshape(-1, 2)
    rel = alpha[None, :, :] - grid[:, None, :]
    angle = np.arctan2(rel[..., 1], rel[..., 0])
    steps = np.diff(np.concatenate([angle, angle[:, :1]], axis=1), axis=1)
    windings = np.sum((steps + math.pi) % (2 * math.pi) - math.pi, axis=1) / (2 * math.pi)
    return int(np.max(np.abs(np.round(windings))))


def fourier_peak(coefficients) -> float:
    """The largest |alpha| (rad) a Fourier gait reaches over its cycle: the largest of dense phase samples,
    each joint's refined by a bounded scalar search between the samples beside it (to ~1e-10 rad)."""
    from scipy.optimize import minimize_scalar  # lazy: scipy loads only for a fourier gait

    c = np.asarray(coefficients, dtype=float).reshape(-1, 2)
    count = PEAK_SAMPLES_PER_HARMONIC * max(1, (len(c) - 1) // 2)
    phases = np.linspace(0.0, 2 * math.pi, count, endpoint=False)
    step = 2 * math.pi / count
    peak = 0.0
    for joint in range(2):
        best = phases[int(np.argmax(np.abs(fourier_angle(c, joint, phases))))]
        found = minimize_scalar(
            lambda p, j=joint: -abs(float(fourier_angle(c, j, p))),
            bounds=(best - step, best + step),
            method="bounded",
            options={"xatol": 1e-10},
        )
        peak = max(peak, -float(found.fun), float(np.max(np.abs(fourier_angle(c, joint, phases)))))
    return peak


def check_fourier_rows(coefficients, field: str = "gait.fourier") -> np.ndarray:
    """The Fourier coefficients as a (2H + 1, 2) array, or a one-line ConfigError naming ``field``."""
    c = np.asarray(coefficients, dtype=float).reshape(-1, 2) if len(coefficients) else np.zeros((0, 2))
    if len(c) < 3 or len(c) % 2 == 0:
        raise ConfigError(
            f"{field}: a fourier gait needs 2 H + 1 rows (alpha1, alpha2): the mean, then cos n phi and "
            f"sin n phi for n = 1..H, H >= 1; got {len(c)} rows"
        )
    if not np.any(c[1:]):
        raise ConfigError(f"{field}: every harmonic is zero, so the gait does not move")
    return c


def commandable_limit(params) -> float:
    """The largest joint command (rad) that keeps both true joint angles inside the mechanism's range."""
    g = params.geometry
    return g.joint_limit_rad - max(abs(g.rear_joint_zero_rad), abs(g.front_joint_zero_rad))


def gait_peak(kind: str, amplitude_rad: float, corners, ellipse_ratio: float, fourier=()) -> float:
    """The largest |alpha| (rad) a gait of these (valid) parameters reaches at any instant: a polygon's largest
    corner, a Fourier series' peak, a circle's larger semi-axis, a square's or bi-square's amplitude."""
    if kind == "polygon":
        return float(np.max(np.abs(np.asarray(corners, dtype=float))))
    if kind == "fourier":
        return fourier_peak(fourier)
    if kind == "circle":
        return amplitude_rad * max(1.0, ellipse_ratio)
    return amplitude_rad  # square and bisquare reach +-A on both joints


def check_gait_shape(
    kind: str, amplitude_rad: float, corners, ellipse_ratio: float, limit_rad: float, fourier=()
) -> None:
    """Refuse a polygon with fewer than three distinct corners or two equal consecutive ones, a Fourier
    series of the wrong length, and any gait whose largest |alpha| (rad) passes ``limit_rad`` at any
    instant; one line naming the field."""
    if kind == "polygon":
        pts = np.asarray(corners, dtype=float).reshape(-1, 2) if len(corners) else np.zeros((0, 2))
        distinct = {tuple(np.round(p, 12)) for p in pts}
        if len(distinct) < 3:
            raise ConfigError(f"gait.corners: a polygon gait needs at least 3 distinct corners, got {len(distinct)}")
        if np.any(np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1) == 0):
            raise ConfigError("gait.corners: two consecutive corners are equal")
    elif kind == "fourier":
        check_fourier_rows(fourier)
    peak = gait_peak(kind, amplitude_rad, corners, ellipse_ratio, fourier)
    if peak > limit_rad + 1e-12:
        field = {"polygon": "gait.corners", "fourier": "gait.fourier"}.get(kind, "gait.amplitude_rad")
        raise ConfigError(
            f"{field}: the gait reaches |alpha| = {peak:.4g} rad, beyond the joint range "
            f"+-{limit_rad:.4f} rad (geometry.joint_limit_rad less the joint zero offsets)"
        )
