"""The plant interface the application drives (the controllers see it through controllers.measurement), and
the analytic model (ideal joints) as a plant."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from twin.analytic import AnalyticModel
from twin.errors import ConfigError
from twin.joint_motion import JointMotion, JointReference
from twin.params import Robot, whole_periods
from twin.sensors import joint_zeros
from twin.stop import StopToken
from twin.trajectory import Trajectory


class Plant(Protocol):
    """What a controller may do with a swimmer: the MuJoCo twin and the analytic model both implement it."""

    control_period_s: float

    def reset(self, pose=(0.0, 0.0, 0.0), shape=(0.0, 0.0), velocity=(0.0, 0.0, 0.0)) -> None:
        """Start at ``pose`` (central link x, y, theta) moving with ``velocity``, the joints at the commanded
        ``shape`` (what the encoders read); clear the record."""

    def set_reference(self, reference: JointReference, t0: float | None = None) -> None:
        """Follow ``reference`` from time ``t0`` (default: now)."""

    def advance(self, duration_s: float) -> None: ...

    def time_s(self) -> float: ...

    def pose(self) -> np.ndarray: ...

    def joint_angles(self) -> np.ndarray: ...

    def trajectory(self) -> Trajectory: ...


@dataclass(frozen=True)
class Shifted:
    """A joint reference started at time t0, as true joint angles: reference(t - t0) + the joints' zero
    offsets, with its corners shifted in time alike."""

    reference: JointReference
    t0: float
    zero: np.ndarray
    motion: JointMotion = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "motion", self.reference.motion.shifted(self.t0, self.zero))

    @property
    def period_s(self) -> float:
        return self.reference.period_s

    @property
    def start(self) -> np.ndarray:
        return self.reference.start + self.zero

    @property
    def breakpoints(self) -> np.ndarray:
        return np.sort((self.reference.breakpoints + self.t0) % self.reference.period_s)

    def __call__(self, t):
        return self.motion(t)

    def corners_between(self, a: float, b: float) -> np.ndarray:
        period = self.reference.period_s
        k0, k1 = int(np.floor((a - self.t0) / period)), int(np.ceil((b - self.t0) / period))
        times = np.concatenate([self.t0 + k * period + self.reference.breakpoints for k in range(k0, k1 + 1)])
        return np.unique(np.concatenate([[a, b], times[(times > a) & (times < b)]]))


class AnalyticPlant:
    """The analytic inertial model as a plant: the joints follow the reference exactly (ideal motors)."""

    def __init__(self, params: Robot, stop: StopToken | None = None):
        """``stop``: the token whose request stops a run at the next advance (a fresh one: never)."""
        self.params = params
        self.model = AnalyticModel(params, stop or StopToken())
        self.zero = joint_zeros(params)
        self.control_period_s = params.pd.period_s
        self.reset()

    def reset(self, pose=(0.0, 0.0, 0.0), shape=(0.0, 0.0), velocity=(0.0, 0.0, 0.0)) -> None:
        self._t = 0.0
        self._state = np.concatenate([pose, velocity]).astype(float)
        self._shape = np.asarray(shape, dtype=float) + self.zero
        self._alpha_dot = np.zeros(2)
        self.reference: Shifted | None = None
        self._log: dict[str, list] = {"t": [0.0], "state": [self._state.copy()], "alpha": [self._shape.copy()]}

    def set_reference(self, reference: JointReference, t0: float | None = None) -> None:
        self.reference = Shifted(reference, self._t if t0 is None else t0, self.zero)

    def advance(self, duration_s: float) -> None:
        """Integrate a whole number of control periods, the joints on the reference (or held still)."""
        whole_periods(duration_s, self.control_period_s)
        self.model.stop.check()
        a, b = self._t, self._t + duration_s
        if self.reference is None:
            raise ConfigError("set_reference() before advance() on the analytic plant")
        grid = np.linspace(a, b, max(2, round(duration_s * self.params.sim.sample_rate_hz) + 1))
        out, self._state = self.model.integrate(
            self.reference,
            self.reference.corners_between(a, b),
            grid,
            self._state,
            "inertial",
            alpha_dot_before=self._alpha_dot,
        )
        alpha = self.reference(grid)[0]
        self._alpha_dot = self.reference(b - 1e-9 * self.reference.period_s)[1]  # just before the end
        self._t = b
        for key, values in (("t", grid[1:]), ("state", out[1:]), ("alpha", alpha[1:])):
            self._log[key].extend(values)

    def time_s(self) -> float:
        return self._t

    def pose(self) -> np.ndarray:
        return self._state[:3].copy()

    def joint_angles(self) -> np.ndarray:
        return np.asarray(self._log["alpha"][-1]).copy()

    def trajectory(self) -> Trajectory:
        state, alpha = np.array(self._log["state"]), np.array(self._log["alpha"])
        return Trajectory(
            t=np.array(self._log["t"]),
            pose=state[:, :3],
            velocity=state[:, 3:],
            alpha=alpha,
            alpha_ref=alpha,
            cycle_period_s=0.0,
            cycles=0,
            wall_time_s=0.0,
        )
