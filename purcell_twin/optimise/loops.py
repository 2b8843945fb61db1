"""Operations on gait loops given as Fourier rows ((2H + 1, 2): each joint's mean, then cos n and sin n per
harmonic, rad): the mirror image, the same loop started later, and the blend of two loops aligned in phase,
which make start gaits for a search (docs/design.md §9.4)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from controllers.gaits import started_later

PHASE_SAMPLES = 360  # the phases tried before the local refinement: one degree apart


def mirrored(rows: np.ndarray) -> np.ndarray:
    """The loop reflected through the origin of shape space, alpha -> -alpha: the swimmer's mirror image about
    its central link, which (for a swimmer symmetric about that line) swims as fast and turns the other way."""
    return -np.asarray(rows, dtype=float)


def _distance(rows: np.ndarray, reference: np.ndarray) -> float:
    """Twice the mean square distance between two loops over a period, about their means (Parseval: the sum of
    the squared differences of their cos and sin coefficients)."""
    return float(np.sum((rows[1:] - reference[1:]) ** 2))


def aligned(rows: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``rows`` started at the phase that brings it nearest ``reference`` over the period: the best of
    PHASE_SAMPLES phases, refined by a bounded scalar search within a sample either side."""
    phases = np.arange(PHASE_SAMPLES) * 2 * np.pi / PHASE_SAMPLES
    best = min(phases, key=lambda p: _distance(started_later(rows, p), reference))
    step = 2 * np.pi / PHASE_SAMPLES
    found = minimize_scalar(
        lambda p: _distance(started_later(rows, p), reference), bounds=(best - step, best + step), method="bounded"
    )
    return started_later(rows, float(found.x))


def blended(first: np.ndarray, second: np.ndarray, share: float) -> np.ndarray:
    """The loop ``share`` of the way from ``first`` to ``second`` (started at the phase nearest ``first``): a
    convex combination, so within any bound on |alpha| both loops keep."""
    first = np.asarray(first, dtype=float)
    return (1.0 - share) * first + share * aligned(np.asarray(second, dtype=float), first)
