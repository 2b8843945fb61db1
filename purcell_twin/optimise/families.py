"""The gait families an optimisation searches, each a map from a point of its coordinates to the parameter
overrides that select the gait: Fourier series, squares and ellipses offset along the shape-space diagonal.
A point whose gait would pass the amplitude bound is shrunk towards the origin of shape space until it
reaches it (radially), so that every point of the search box is a gait the joints can make."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.gaits import gait_from_params, square_corners
from controllers.shape_space import fourier_peak
from purcell_twin.settings import config

SMALLEST_AMPLITUDE = 0.05  # of the bound: below it a square or an ellipse hardly swims
# of the bound: the largest diagonal offset searched. The offset steers (about 0.7 rad per cycle per rad of offset
# for the square of 1.1 rad at 2 s on the twin): half the bound turns far beyond the steering family's 0.3 rad
LARGEST_OFFSET = 0.5


@dataclass(frozen=True)
class Family:
    """A gait family: its coordinates' names and ranges (rad), the largest |alpha| its gaits may reach."""

    name: str
    coordinates: tuple[str, ...]
    low: np.ndarray
    high: np.ndarray
    bound_rad: float

    def peak(self, x: np.ndarray) -> float:
        """The largest |alpha| (rad) of the gait at x."""
        if self.name == "fourier":
            return fourier_peak(fourier_rows(x))
        spread = x[0] if self.name == "square" else max(x[0], x[1])
        return float(spread + abs(x[-1]))

    def repaired(self, x) -> np.ndarray:
        """x itself if its gait stays within the bound (and, for a Fourier series, traverses its loop once per
        period: :func:`once_per_period`), else x scaled towards the origin until it reaches the bound."""
        x = np.asarray(x, dtype=float)
        if self.name == "fourier":
            x = once_per_period(x)
        peak = self.peak(x)
        return x if peak <= self.bound_rad else x * (self.bound_rad / peak)

    def overrides(self, x) -> dict:
        """The dotted overrides that select the gait at x (after :meth:`repaired`)."""
        x = self.repaired(x)
        if self.name == "square":
            corners = square_corners(float(x[0])) + float(x[1])
            return {"gait.kind": "polygon", "gait.corners": _pairs(corners)}
        rows = fourier_rows(x) if self.name == "fourier" else ellipse_rows(x)
        return {"gait.kind": "fourier", "gait.fourier": _pairs(rows), "gait.direction": "ccw"}

    def describe(self, x) -> dict:
        """The gait at x by its coordinates (after :meth:`repaired`), for the report."""
        return dict(zip(self.coordinates, map(float, self.repaired(x))))


def once_per_period(x) -> np.ndarray:
    """The Fourier point x with every higher harmonic n >= 2 no larger than the fundamental (the norm of both
    joints' cos and sin coefficients), each one scaled down to it where it is larger. A loop traversed k times
    per period has only harmonics that are multiples of k: at a fixed period it would be a faster gait in
    disguise (the period T / k), not a loop of period T."""
    rows = fourier_rows(x).copy()
    norms = np.linalg.norm(rows[1:].reshape(-1, 2, 2), axis=(1, 2))  # per harmonic: its cos and sin rows
    for n in range(1, len(norms)):
        if norms[n] > norms[0]:
            rows[2 * n + 1 : 2 * n + 3] *= norms[0] / norms[n]
    return rows.T.reshape(-1)


def fourier_rows(x) -> np.ndarray:
    """The (2H + 1, 2) Fourier coefficients of a point: alpha1's rows, then alpha2's."""
    x = np.asarray(x, dtype=float)
    return x.reshape(2, -1).T


def ellipse_rows(x) -> np.ndarray:
    """An ellipse of semi-axes x[0] (alpha1), x[1] (alpha2) about (c, c), c = x[2], as a one-harmonic series."""
    a1, a2, c = (float(v) for v in x)
    return np.array([[c, c], [a1, 0.0], [0.0, a2]])


def fourier_of(alpha: np.ndarray, harmonics: int) -> np.ndarray:
    """The first ``harmonics`` terms of the Fourier series of one period of joint angles ``alpha`` ((N, 2) rad,
    sampled evenly from the start, N > 2 H), as (2H + 1, 2) rows: numpy's real FFT, scaled."""
    spectrum = np.fft.rfft(alpha, axis=0) / len(alpha)
    rows = [spectrum[0].real]
    for n in range(1, harmonics + 1):
        rows += [2 * spectrum[n].real, -2 * spectrum[n].imag]
    return np.array(rows)


def gait_loop(preset: str, overrides: dict, samples: int = 400) -> np.ndarray:
    """One period of the joint angles (rad) of the gait the overrides select, ``samples`` evenly from its start."""
    gait = gait_from_params(config.load(preset, dotted=overrides))
    return gait(np.arange(samples) * gait.period_s / samples)[0]


def searched_rows(rows: np.ndarray, bound_rad: float) -> np.ndarray:
    """Fourier rows as the fourier family's search runs them: within the bound, traversed once per period."""
    harmonics = (len(rows) - 1) // 2
    return fourier_rows(family("fourier", bound_rad, harmonics).repaired(np.asarray(rows, dtype=float).T.reshape(-1)))


def start_rows(preset: str, overrides: dict, harmonics: int) -> np.ndarray:
    """The first ``harmonics`` Fourier rows ((2H + 1, 2) rad) of the loop the overrides select: a start gait as
    the fourier family writes it (a loop with corners rounded by the truncation)."""
    return fourier_of(gait_loop(preset, overrides), harmonics)


def _pairs(rows: np.ndarray) -> list[list[float]]:
    return [[float(a), float(b)] for a, b in rows]


def family(name: str, bound_rad: float, harmonics: int = 2) -> Family:
    """The family ``name`` within ``bound_rad``: fourier (each joint's mean, cos n and sin n coefficients, each
    within the bound), square (half-side and diagonal offset) or circle (the two semi-axes and the offset)."""
    b, small = bound_rad, SMALLEST_AMPLITUDE * bound_rad
    if name == "fourier":
        terms = ["mean"] + [f"{kind}{n}" for n in range(1, harmonics + 1) for kind in ("cos", "sin")]
        names = tuple(f"alpha{j}.{t}" for j in (1, 2) for t in terms)
        low, high = np.full(len(names), -b), np.full(len(names), b)
    elif name == "square":
        c = LARGEST_OFFSET * b
        names, low, high = ("amplitude_rad", "offset_rad"), np.array([small, -c]), np.array([b, c])
    elif name == "circle":
        names = ("alpha1_amplitude_rad", "alpha2_amplitude_rad", "offset_rad")
        c = LARGEST_OFFSET * b
        low, high = np.array([small, small, -c]), np.array([b, b, c])
    else:
        raise ValueError(f"no gait family {name!r}")
    return Family(name, names, low, high, bound_rad)
