"""Prescribed joint motions as piecewise functions of time (a cubic plus harmonics per segment, rad),
evaluated in compiled code: by every joint reference, and inside the analytic model's right-hand side; the contract
every joint reference meets, and recorded joints replayed as one."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def motion_at(t, starts, poly, harmonic, omega, periodic, shift, alpha, alpha_dot, alpha_ddot):
    """Into the (2,) arrays: alpha (rad), alpha_dot (rad/s), alpha_ddot (rad/s^2) at time t (s). Segment k
    spans [starts[k], starts[k + 1]) of the phase t - shift (taken modulo starts[-1] when ``periodic``); a
    phase outside [starts[0], starts[-1]] extends the first or last segment."""
    phase = t - shift
    if periodic:
        phase = phase % starts[-1]
    k = min(max(np.searchsorted(starts, phase, side="right") - 1, 0), poly.shape[0] - 1)
    tau = phase - starts[k]
    for j in range(2):
        p0, p1, p2, p3 = poly[k, 0, j], poly[k, 1, j], poly[k, 2, j], poly[k, 3, j]
        alpha[j] = p0 + tau * (p1 + tau * (p2 + tau * p3))
        alpha_dot[j] = p1 + tau * (2 * p2 + 3 * tau * p3)
        alpha_ddot[j] = 2 * p2 + 6 * tau * p3
    for h in range(omega.shape[1]):
        w = omega[k, h]
        c, s = math.cos(w * tau), math.sin(w * tau)
        for j in range(2):
            hc, hs = harmonic[k, h, 0, j], harmonic[k, h, 1, j]
            alpha[j] = alpha[j] + hc * c + hs * s
            alpha_dot[j] = alpha_dot[j] + w * (hs * c - hc * s)
            alpha_ddot[j] = alpha_ddot[j] - w * w * (hc * c + hs * s)


@njit(cache=True)
def _motion_many(t, starts, poly, harmonic, omega, periodic, shift):
    n = t.shape[0]
    alpha, alpha_dot, alpha_ddot = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    for i in range(n):
        motion_at(t[i], starts, poly, harmonic, omega, periodic, shift, alpha[i], alpha_dot[i], alpha_ddot[i])
    return alpha, alpha_dot, alpha_ddot


@dataclass(frozen=True)
class JointMotion:
    """alpha(t) = sum_i poly[k, i] tau^i + sum_h (harmonic[k, h, 0] cos(omega[k, h] tau) + harmonic[k, h, 1]
    sin(omega[k, h] tau)) on segment k, tau the time since the segment's start; periodic with period
    ``starts[-1]``, or not."""

    starts: np.ndarray  # (n + 1,) s, the segments' boundaries in phase
    poly: np.ndarray  # (n, 4, 2) rad/s^i, the coefficients of tau^i
    harmonic: np.ndarray  # (n, H, 2, 2) rad, harmonic h's coefficients of cos(omega tau) and sin(omega tau)
    omega: np.ndarray  # (n, H) rad/s, the harmonics' angular frequencies
    periodic: bool = True
    shift_s: float = 0.0  # s, the time at which the phase is zero

    def __post_init__(self):
        for name in ("starts", "poly", "harmonic", "omega"):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype=float))

    @classmethod
    def polynomial(cls, starts, poly, periodic: bool = True) -> JointMotion:
        """Piecewise cubic (or lower) segments, no harmonic."""
        n = len(starts) - 1
        return cls(starts, poly, np.zeros((n, 0, 2, 2)), np.zeros((n, 0)), periodic)

    def shifted(self, t0: float, offset) -> JointMotion:
        """The same motion started at t0 (s) and offset by ``offset`` (2,) rad."""
        poly = self.poly.copy()
        poly[:, 0] += np.asarray(offset, dtype=float)
        return JointMotion(self.starts, poly, self.harmonic, self.omega, self.periodic, self.shift_s + t0)

    @property
    def arguments(self) -> tuple:
        """The arguments of :func:`motion_at` after t, in order."""
        return self.starts, self.poly, self.harmonic, self.omega, self.periodic, self.shift_s

    def __call__(self, t):
        """alpha, alpha_dot, alpha_ddot, each of shape t.shape + (2,), in rad, rad/s, rad/s^2."""
        t = np.asarray(t, dtype=float)
        alpha, alpha_dot, alpha_ddot = _motion_many(np.ascontiguousarray(t.reshape(-1)), *self.arguments)
        shape = t.shape + (2,)
        return alpha.reshape(shape), alpha_dot.reshape(shape), alpha_ddot.reshape(shape)


@runtime_checkable
class JointReference(Protocol):
    """Joint angles commanded over time, what every plant follows: gaits, primitives' gaits, replayed
    joints, references started later (``Shifted``) and the tests' held shapes implement it."""

    @property
    def period_s(self) -> float:
        """The period of one cycle, s."""
        ...

    @property
    def motion(self) -> JointMotion:
        """The same angles as a piecewise function, for compiled code."""
        ...

    @property
    def start(self) -> np.ndarray:
        """(alpha1, alpha2) at t = 0, rad."""
        ...

    @property
    def breakpoints(self) -> np.ndarray:
        """Times in [0, period) where alpha_dot or alpha_ddot jumps (a piecewise gait's corners), s."""
        ...

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """alpha (rad), alpha_dot (rad/s), alpha_ddot (rad/s^2) at the times t (s), each (..., 2)."""
        ...


@dataclass(frozen=True)
class ReplayedJoints:
    """Recorded joint angles as a twice-differentiable reference (a cubic spline through the samples),
    presented like a gait of the recorded gait's period."""

    t: np.ndarray
    alpha: np.ndarray
    period_s: float
    motion: JointMotion = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        from scipy.interpolate import CubicSpline  # here: scipy loads only where joints are replayed

        spline = CubicSpline(self.t, self.alpha, axis=0)  # beyond the samples, its end cubics extend
        object.__setattr__(self, "motion", JointMotion.polynomial(spline.x, spline.c[::-1].swapaxes(0, 1), False))

    @property
    def start(self) -> np.ndarray:
        return self.alpha[0].copy()

    @property
    def breakpoints(self) -> np.ndarray:
        return np.array([0.0])  # smooth: no velocity jumps anywhere

    def __call__(self, t):
        return self.motion(t)
