"""The inner loop end to end: identify both motors on the twin, design the PD, and measure the achieved
step and ramp responses on the twin (the paper's Figure 7)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np

from controllers.motor_id import identify
from controllers.pd_design import Design, design, step_metrics
from controllers.shape_space import commandable_limit
from purcell_twin.settings import config
from purcell_twin.settings.params import Params
from twin.joint_motion import JointMotion
from twin.mjcf import JOINTS
from twin.stop import StopToken
from twin.twin_plant import TwinPlant

STEP_FRACTION = 0.95  # the step spans this fraction of the commandable range, keeping clear of the stops
T_BEFORE_S = 0.2  # time held before the step or ramp starts


@dataclass(frozen=True)
class JointProfile:
    """A reference for one joint, piecewise linear through (times, angles); the other joint held at 0."""

    joint: int
    times: np.ndarray
    angles: np.ndarray
    motion: JointMotion = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        """Linear between the knots, held before the first and after the last (their segments are flat)."""
        poly = np.zeros((len(self.times) - 1, 4, 2))
        poly[:, 0, self.joint] = self.angles[:-1]
        poly[:, 1, self.joint] = np.diff(self.angles) / np.diff(self.times)
        object.__setattr__(self, "motion", JointMotion.polynomial(self.times, poly, periodic=False))

    @property
    def period_s(self) -> float:
        """The profile's span, s (it is not repeated)."""
        return float(self.times[-1])

    @property
    def start(self) -> np.ndarray:
        return self.motion(np.zeros(1))[0][0]

    @property
    def breakpoints(self) -> np.ndarray:
        """The knots inside the span, where the angular rate jumps, s."""
        return self.times[1:-1]

    def __call__(self, t):
        return self.motion(t)


def bench_signals(params: Params) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """The step (full range, from -S to +S) and the ramp (at the translation gait's joint speed): knot
    times, knot angles and duration."""
    s = STEP_FRACTION * commandable_limit(params)
    speed = 8 * params.gait.amplitude_rad / params.gait.period_s  # rad/s along a square gait's edge
    t_ramp = 2 * s / speed
    step = (
        np.array([0.0, T_BEFORE_S, T_BEFORE_S + 1e-9, 10.0]),
        np.array([-s, -s, s, s]),
        T_BEFORE_S + 4 * params.pd.settling_time_s,
    )
    ramp = (
        np.array([0.0, T_BEFORE_S, T_BEFORE_S + t_ramp, 100.0]),
        np.array([-s, -s, s, s]),
        T_BEFORE_S + t_ramp + 2 * params.pd.settling_time_s,
    )
    return {"step": step, "ramp": ramp}


def _whole(duration_s: float, period_s: float) -> float:
    return round(duration_s / period_s) * period_s


def responses(params: Params, stop: StopToken | None = None) -> tuple[dict, dict]:
    """Step and ramp of each joint on the twin under its PD: metrics and the sampled series."""
    plant = TwinPlant(params, stop)
    metrics: dict[str, dict] = {}
    series: dict[str, dict] = {}
    for name, (times, angles, duration) in bench_signals(params).items():
        for j, joint in enumerate(JOINTS):
            shape = np.zeros(2)
            shape[j] = angles[0]
            plant.reset(shape=shape)
            plant.set_reference(JointProfile(j, times, angles))
            plant.advance(_whole(duration, plant.control_period_s), record_every=1)
            traj = plant.trajectory()
            y = traj.alpha[:, j] - plant.zero[j]  # the joint as commanded (encoder frame), unquantised
            ref = traj.alpha_ref[:, j] - plant.zero[j]
            series[f"{name}_{joint}"] = {
                "t": traj.t,
                "reference": ref,
                "angle": y,
                "voltage": traj.extra["voltage"][:, j],
            }
            if name == "step":
                m = step_metrics(traj.t, y, angles[0], angles[-1], T_BEFORE_S).as_dict()
            else:
                during = (traj.t > T_BEFORE_S) & (traj.t <= times[2])
                err = ref - y
                second_half = during & (traj.t > 0.5 * (T_BEFORE_S + times[2]))
                m = {
                    "speed_rad_s": float((angles[2] - angles[1]) / (times[2] - times[1])),
                    "rms_tracking_error_rad": float(np.sqrt(np.mean(err[during] ** 2))),
                    "max_abs_tracking_error_rad": float(np.max(np.abs(err[during]))),
                    "steady_lag_rad": float(np.mean(err[second_half])),
                }
            metrics.setdefault(joint, {})[name] = m
    return metrics, series


def tune(params: Params, stop: StopToken | None = None) -> tuple[dict, Design]:
    """Identify both motors; design one gain set (the firmware's) from their mean K and tau."""
    fits = identify(TwinPlant(params, stop), params)
    K = float(np.mean([f.K_rad_s_per_v for f in fits.values()]))
    tau = float(np.mean([f.tau_s for f in fits.values()]))
    step = 2 * STEP_FRACTION * commandable_limit(params)
    return fits, design(K, tau, params.pd, params.motor.voltage_v, step)


class MotorSummary(TypedDict):
    """The JSON summary of ``motor``: both motors identified, the PD designed, and its step and ramp on the
    twin, per joint."""

    identification: dict
    design: dict
    twin: dict[str, dict]
    sim_time_s: float
    wall_time_s: float


def run_motor(params: Params, stop: StopToken | None = None) -> tuple[MotorSummary, dict, Params]:
    """Identify, design, verify. Returns the JSON summary, the response series and the parameters with
    the designed gains."""
    start = time.perf_counter()
    fits, result = tune(params, stop)
    tuned = config.apply(
        params, dotted={"pd.kp_v_per_rad": result.kp_v_per_rad, "pd.kd_v_s_per_rad": result.kd_v_s_per_rad}
    )
    metrics, series = responses(tuned, stop)
    speed = metrics[JOINTS[0]]["ramp"]["speed_rad_s"]
    design_out = result.as_dict()
    design_out["predicted"]["ramp_lag_rad"] = speed / result.pole_rad_s
    summary: MotorSummary = {
        "identification": {name: f.as_dict() for name, f in fits.items()}
        | {"K_ratio_rear_over_front": fits["rear"].K_rad_s_per_v / fits["front"].K_rad_s_per_v},
        "design": design_out,
        "twin": metrics,
        "sim_time_s": float(sum(s["t"][-1] for s in series.values())),
        "wall_time_s": time.perf_counter() - start,
    }
    return summary, series, tuned
