"""Motor identification as on the bench: open-loop voltage steps and ramps on a plant that takes voltages
and logs its encoders (the twin, or the robot), least-squares fit of G(s) = K / (s (tau s + 1)) from
voltage to encoder angle."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import cont2discrete, dlsim

from controllers.shape_space import commandable_limit
from twin.mjcf import JOINTS
from twin.params import Robot
from twin.sensors import joint_zeros


class MotorBench(Protocol):
    """What identification needs of the robot: hold voltages over control periods and log the encoders."""

    control_period_s: float

    def reset(self, pose=(0.0, 0.0, 0.0), shape=(0.0, 0.0), velocity=(0.0, 0.0, 0.0)) -> None: ...

    def set_voltage(self, voltage) -> None: ...

    def advance(self, duration_s: float, record_every: int | None = None) -> None: ...

    def encoder_readings(self) -> np.ndarray: ...


@dataclass(frozen=True)
class Experiment:
    """One open-loop run of one motor: voltages held over each control period, and encoder readings."""

    joint: int  # 0 rear, 1 front
    name: str  # "step" or "ramp"
    period_s: float
    voltage_v: np.ndarray  # (n,) V applied over period k
    angle_rad: np.ndarray  # (n + 1,) encoder readings at the period boundaries


@dataclass(frozen=True)
class MotorFit:
    """The identified motor: gain K (rad/s per V), time constant tau (s), and the fit's residual."""

    joint: str
    K_rad_s_per_v: float
    tau_s: float
    rms_residual_rad: float
    samples: int

    def as_dict(self) -> dict:
        return {
            "K_rad_s_per_v": self.K_rad_s_per_v,
            "tau_s": self.tau_s,
            "rms_residual_rad": self.rms_residual_rad,
            "samples": self.samples,
        }


def discrete_motor(K: float, tau: float, period_s: float):
    """K / (s (tau s + 1)) held over each period (ZOH), state (angle, speed), output the angle: the
    discrete system (A, B, C, D, dt) of scipy.signal."""
    return cont2discrete(
        (
            np.array([[0.0, 1.0], [0.0, -1.0 / tau]]),
            np.array([[0.0], [K / tau]]),
            np.array([[1.0, 0.0]]),
            np.array([[0.0]]),
        ),
        period_s,
        method="zoh",
    )


def response(K: float, tau: float, voltage_v: np.ndarray, period_s: float, angle0_rad: float) -> np.ndarray:
    """Angles at the period boundaries of K / (s (tau s + 1)) from rest at angle0 under a zero-order-held
    voltage sequence, (n + 1,) rad."""
    u = np.append(voltage_v, 0.0)[:, None]
    _, y, _ = dlsim(discrete_motor(K, tau, period_s), u, x0=np.array([angle0_rad, 0.0]))
    return y[:, 0]


def fit(experiments: list[Experiment]) -> tuple[float, float, float]:
    """Least-squares K, tau over the experiments (each with its own start angle); returns K, tau and the
    RMS angle residual (rad)."""

    def residuals(x):
        K, tau = np.exp(x[:2])
        return np.concatenate(
            [response(K, tau, e.voltage_v, e.period_s, x0) - e.angle_rad for e, x0 in zip(experiments, x[2:])]
        )

    guess = np.concatenate([np.log([2.0, 0.05]), [e.angle_rad[0] for e in experiments]])
    sol = least_squares(residuals, guess, x_scale="jac")
    K, tau = np.exp(sol.x[:2])
    return float(K), float(tau), float(np.sqrt(np.mean(sol.fun**2)))


def excitations(params: Robot, joint: int) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The bench signals of one motor: (name, start shape, voltage per control period). A half-supply step
    then coasting, and a ramp to minus half supply; durations sized from the datasheet's no-load speed so
    the link sweeps most of its range without reaching the stops."""
    m, h = params.motor, params.pd.period_s
    limit = commandable_limit(params)
    volts = 0.5 * m.voltage_v
    speed = m.no_load_speed_rad_s / m.voltage_v * volts  # rad/s at the step voltage, unloaded
    n_step, n_coast = round(1.1 * limit / speed / h), round(0.3 / h)
    n_ramp = round(2.6 * limit / speed / h)
    step = np.concatenate([np.full(n_step, volts), np.zeros(n_coast)])
    ramp = np.concatenate([-volts * np.arange(1, n_ramp + 1) / n_ramp, np.zeros(n_coast)])
    start = np.zeros(2)
    signals = []
    for name, signal, angle in (("step", step, -0.85 * limit), ("ramp", ramp, 0.85 * limit)):
        shape = start.copy()
        shape[joint] = angle
        signals.append((name, shape, signal))
    return signals


def run_experiments(plant: MotorBench, params: Robot, joint: int) -> list[Experiment]:
    """Drive one motor of ``plant`` open loop (the other motor's terminals shorted, 0 V), link in water,
    swimmer free; record the encoder at every control period."""
    h = plant.control_period_s
    out = []
    for name, shape, signal in excitations(params, joint):
        plant.reset(shape=shape)
        voltage = np.zeros(2)
        for v in signal:
            voltage[joint] = v
            plant.set_voltage(voltage)
            plant.advance(h, record_every=1)
        reading = plant.encoder_readings()[:, joint]
        margin = params.geometry.joint_limit_rad - np.max(np.abs(reading + joint_zeros(params)[joint]))
        if margin < 0.02:
            raise RuntimeError(
                f"identification {name} of the {JOINTS[joint]} motor reached the joint stop; "
                "the excitation is too strong for these parameters"
            )
        out.append(Experiment(joint, name, h, signal.copy(), reading))
    return out


def identify(plant: MotorBench, params: Robot) -> dict[str, MotorFit]:
    """K and tau of each motor of ``plant``, with residuals."""
    fits = {}
    for j, name in enumerate(JOINTS):
        experiments = run_experiments(plant, params, j)
        K, tau, rms = fit(experiments)
        fits[name] = MotorFit(name, K, tau, rms, sum(len(e.angle_rad) for e in experiments))
    return fits
