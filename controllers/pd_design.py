"""PD design for a motor identified as K / (s (tau s + 1)): closed-form gains for a closed-loop pole,
the pole sized for a saturated full-range step, checked by the discrete closed-loop poles (root locus)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.signal import cont2discrete

from controllers.motor_id import discrete_motor
from twin.errors import ConfigError
from twin.firmware import JointPD
from twin.params import PD

BAND = 0.02  # settling band, fraction of the step


@dataclass(frozen=True)
class StepMetrics:
    """Settling time into the 2 % band (s, inf if never), overshoot (% of the step), final error (rad)."""

    settling_time_s: float
    overshoot_pct: float
    steady_state_error_rad: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def step_metrics(t: np.ndarray, y: np.ndarray, start: float, target: float, t_step: float = 0.0) -> StepMetrics:
    """Metrics of a step from ``start`` to ``target`` applied at ``t_step``; the steady-state error is the
    mean over the last 10 % of the record."""
    size = target - start
    after = t >= t_step
    outside = np.abs(y - target) > BAND * abs(size)
    late = np.flatnonzero(outside & after)
    if late.size == 0:
        settle = 0.0
    elif late[-1] == len(t) - 1:
        settle = float("inf")
    else:
        settle = float(t[late[-1] + 1] - t_step)
    overshoot = max(0.0, float(np.max((y[after] - target) * np.sign(size)))) / abs(size) * 100
    tail = t >= t[-1] - 0.1 * (t[-1] - t_step)
    return StepMetrics(settle, overshoot, float(np.mean(np.abs(y[tail] - target))))


def gains_for_pole(K: float, tau: float, pole_rad_s: float) -> tuple[float, float]:
    """Kp, Kd placing the closed loop at one real pole -a: the PD zero cancels the motor pole (Kd = tau Kp)
    and K Kp = a, so the linear loop is a / s and a step settles as exp(-a t), never overshooting."""
    kp = pole_rad_s / K
    return kp, tau * kp


def _discrete_loop(K: float, tau: float, kp: float, kd: float, tf: float, h: float):
    """Numerator and denominator of the ZOH plant and of the filtered PD, as polynomials in z."""
    num, den, _ = cont2discrete(([K], [tau, 1.0, 0.0]), h, method="zoh")
    plant_num, plant_den = np.trim_zeros(np.atleast_1d(np.squeeze(num)), "f"), np.atleast_1d(den)
    # u = kp e + d, d_k = (tf d_{k-1} + kd (e_k - e_{k-1})) / (tf + h)
    ctrl_num = np.polyadd(kp * np.array([tf + h, -tf]), kd * np.array([1.0, -1.0]))
    ctrl_den = np.array([tf + h, -tf])
    return plant_num, plant_den, ctrl_num, ctrl_den


def closed_loop_poles(K: float, tau: float, kp: float, kd: float, tf: float, h: float) -> np.ndarray:
    """Poles (z plane) of the sampled loop: ZOH plant, PD on the reading at the period start."""
    pn, pd_, cn, cd = _discrete_loop(K, tau, kp, kd, tf, h)
    return np.roots(np.polyadd(np.polymul(pd_, cd), np.polymul(pn, cn)))


def simulate_step(
    K: float, tau: float, gains: PD, v_max: float, step_rad: float, duration_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """The identified model under the discrete PD (ZOH, filtered derivative, saturation): a step of
    ``step_rad`` from rest at 0. Returns boundary times and angles."""
    h = 1.0 / gains.rate_hz
    a_d, b_d, *_ = discrete_motor(K, tau, h)
    pd = JointPD(gains, v_max, h)
    pd.reset(np.zeros(1))
    n = round(duration_s / h)
    x, y = np.zeros(2), np.empty(n + 1)
    y[0] = 0.0
    ref = np.array([step_rad])
    for k in range(n):
        u = pd.update(ref, x[:1])[0]
        x = a_d @ x + b_d[:, 0] * u
        y[k + 1] = x[0]
    return np.arange(n + 1) * h, y


def min_damping_ratio(z: np.ndarray, h: float) -> float:
    """Smallest damping ratio of the z-plane poles, through s = ln(z) / h (1 for real poles)."""
    s = np.log(z.astype(complex)) / h
    zeta = np.where(np.abs(s) > 0, -s.real / np.maximum(np.abs(s), 1e-300), 1.0)
    return float(np.min(np.where(np.abs(z.imag) > 1e-12, zeta, np.sign(-s.real))))


@dataclass(frozen=True)
class Design:
    """The designed PD and the evidence that it meets the specification on the identified model."""

    K_rad_s_per_v: float
    tau_s: float
    pole_rad_s: float
    kp_v_per_rad: float
    kd_v_s_per_rad: float
    step_rad: float
    predicted: StepMetrics
    locus: list[dict]

    def as_dict(self) -> dict:
        out = dataclasses.asdict(self)
        out["predicted"] = self.predicted.as_dict()
        return out


def design(K: float, tau: float, pd: PD, v_max: float, step_rad: float) -> Design:
    """Pick the smallest pole a for which the saturated, discrete loop settles a ``step_rad`` step within
    ``pd.settling_time_s``; gains from :func:`gains_for_pole`; root locus over 0.1x to 10x the gains."""
    target = pd.settling_time_s
    horizon = 4 * target + 1.0

    def predicted(a) -> StepMetrics:
        kp, kd = gains_for_pole(K, tau, a)
        gains = dataclasses.replace(pd, kp_v_per_rad=kp, kd_v_s_per_rad=kd)
        return step_metrics(*simulate_step(K, tau, gains, v_max, step_rad, horizon), 0.0, step_rad)

    def settle(a) -> float:
        return predicted(a).settling_time_s

    lo, hi = 1.0, 0.5 * pd.rate_hz  # rad/s; the upper end keeps the pole well inside the sampling band
    if settle(hi) > target:
        raise ConfigError(
            f"pd.settling_time_s = {target:g} s: no PD settles a {step_rad:.2f} rad step that fast "
            f"with +-{v_max:g} V (K = {K:.3g} rad/s/V, tau = {tau:.3g} s)"
        )
    pole = brentq(lambda a: min(settle(a), horizon) - target, lo, hi, xtol=1e-3) if settle(lo) > target else lo
    kp, kd = gains_for_pole(K, tau, pole)
    h = pd.period_s
    locus = []
    for scale in np.geomspace(0.1, 10.0, 21):
        z = closed_loop_poles(K, tau, scale * kp, scale * kd, pd.derivative_filter_s, h)
        locus.append(
            {
                "gain_scale": float(scale),
                "max_abs_pole": float(np.max(np.abs(z))),
                "min_damping_ratio": min_damping_ratio(z, h),
                "poles": [[float(p.real), float(p.imag)] for p in z],
            }
        )
    return Design(K, tau, float(pole), kp, kd, step_rad, predicted(pole), locus)
