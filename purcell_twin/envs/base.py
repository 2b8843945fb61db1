"""The MuJoCo twin as a Gymnasium environment, what every task shares: the keyword arguments, the plant stepped
by whole control steps under voltage or joint-target actions, the motors' electrical energy, the robot's own
sensors and the motion capture, termination, truncation, rendering and closing (docs/design.md §11). A task
(purcell_twin.envs.swimmer, purcell_twin.envs.path_follow) adds its observation's last part and its reward."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from controllers.shape_space import commandable_limit
from purcell_twin.envs.render import TopView
from purcell_twin.envs.sensing import MocapFeed
from purcell_twin.envs.settings import Randomisation, number, resolve
from purcell_twin.settings import config
from purcell_twin.settings.params import Params
from twin.errors import ConfigError, SimulationDiverged
from twin.joint_motion import JointMotion
from twin.twin_plant import TwinPlant

ACTION_MODES = ("voltage", "joint_target")
# 20 PD periods: the motion capture's period, so that every step's end brings one new pose sample (and one
# control step's fixed cost, about that of 4 PD periods, is spread over 20)
CONTROL_STEP_S = 0.1
EPISODE_S = 20.0
EPISODE_MAX_S = 1e5  # an episode's record holds a sample a step: 1e6 steps of 0.1 s, some 150 MB, at most
CLOCK_PERIOD_S = 1.0
ENERGY_COST_MPS_PER_W = 0.02  # 1 W of electrical power costs as much reward as 2 cm/s of speed
RESET_NOISE = 0.1  # rad: the start shape's and heading's spread at every reset (Swimmer-v5's 0.1)
RATE_BOUND = 2.0  # the joint rates' bound, in the motors' no-load speeds (the water can drive a joint past it)
SPEED_BOUND_MPS = 1.0  # the float's speed bound, m/s: eight times the fastest gait found (12 cm/s)
POOL_FLOOR = "pool_floor"  # twin.mjcf's pool: its plane's half-sizes are the pool's
OWN_KEYWORDS = (
    "control_step_s",
    "episode_s",
    "action_mode",
    "energy_cost_mps_per_w",
    "clock_period_s",
    "reset_noise",
    "preset",
    "overrides",
    "current",
    "randomize",
    "render_mode",
    "start_pose",
)
SENSOR_NAMES = (  # the observation's shared part, in its order (TwinEnv.observation_names: the whole)
    "encoder_rear_rad",
    "encoder_front_rad",
    "encoder_rear_rate_rad_s",
    "encoder_front_rate_rad_s",
    "clock_sin",
    "clock_cos",
    "mocap_age_s",
)
FRAME_SIZE = (480, 480)  # width, height of a rendered frame, px


def _whole(name: str, value: float, unit_name: str, unit: float) -> int:
    """``value`` as a whole number of ``unit``s, or one error naming the field."""
    n = round(value / unit)
    if n < 1 or abs(n * unit - value) > 1e-9 * max(value, unit):
        raise ConfigError(f"{name} = {value:g} s: valid a whole number of {unit_name} ({unit:g} s), e.g. {10 * unit:g}")
    return n


@dataclasses.dataclass(frozen=True)
class HeldTarget:
    """Joint targets (encoder frame, rad) held constant: what the PD tracks over a joint-target step."""

    target: np.ndarray
    period_s: float

    @property
    def motion(self) -> JointMotion:
        poly = np.zeros((1, 4, 2))
        poly[0, 0] = self.target
        return JointMotion.polynomial(np.array([0.0, self.period_s]), poly, periodic=False)

    @property
    def start(self) -> np.ndarray:
        return self.target.copy()

    @property
    def breakpoints(self) -> np.ndarray:
        return np.zeros(0)

    def __call__(self, t):
        shape = np.shape(t) + (2,)
        return np.broadcast_to(self.target, shape).copy(), np.zeros(shape), np.zeros(shape)


class TwinEnv(gym.Env):
    """The twin driven by a policy every control step (``dt`` s). Keyword arguments (all optional):

    - ``control_step_s`` (0.1): the control step, a whole number of PD periods (1/pd.rate_hz);
    - ``episode_s`` (20): the time limit (truncation), a whole number of control steps;
    - ``action_mode``: ``voltage`` (the two motors' voltages in [-motor.voltage_v, +motor.voltage_v], held over
      the step, the PD bypassed) or ``joint_target`` (two joint targets in the commandable range, encoder
      frame, tracked by the firmware's PD at pd.rate_hz);
    - ``energy_cost_mps_per_w`` (0.02): the reward's cost of the motors' electrical power, (m/s) per W;
    - ``clock_period_s`` (1): the period of the observation's clock (its sin and cos);
    - ``reset_noise`` (0.1): the start shape's (rad, each joint) and heading's (rad) uniform spread;
    - ``preset`` (prototype), ``overrides`` ({dotted path: value}) and any dotted path as a keyword
      (``**{"hydro.C_D": 1.6}``): the parameters, resolved as ``--preset``/``--set`` resolve them;
    - ``current`` ((vx, vy) m/s): fluid.current_x_mps and fluid.current_y_mps;
    - ``randomize`` ({dotted path: (low, high)}): drawn at every reset from the environment's generator, only
      what the twin rewrites in place (purcell_twin.envs.settings.IN_PLACE_PREFIXES);
    - ``render_mode``: None or ``rgb_array``."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": round(1 / CONTROL_STEP_S)}
    TASK_KEYWORDS: tuple[str, ...] = ()  # a task's own keyword arguments
    TASK_NAMES: tuple[str, ...] = ()  # the names of the task's part of the observation, in its order

    def __init__(
        self,
        *,
        control_step_s: float = CONTROL_STEP_S,
        episode_s: float = EPISODE_S,
        action_mode: str = "voltage",
        energy_cost_mps_per_w: float = ENERGY_COST_MPS_PER_W,
        clock_period_s: float = CLOCK_PERIOD_S,
        reset_noise: float = RESET_NOISE,
        preset: str = config.DEFAULT_PRESET,
        overrides: Mapping[str, Any] | None = None,
        current: tuple[float, float] | None = None,
        randomize: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
        task_overrides: Mapping[str, Any] | None = None,
        **dotted: Any,
    ):
        self._check_keywords(dotted)
        settings = {**(task_overrides or {}), **(overrides or {}), **dotted}
        if current is not None:
            settings["fluid.current_x_mps"], settings["fluid.current_y_mps"] = current
        self.params: Params = resolve(preset, settings)
        p = self.params
        if action_mode not in ACTION_MODES:
            raise ConfigError(f"action_mode = {action_mode!r}: valid choices are {', '.join(ACTION_MODES)}")
        self.action_mode = action_mode
        self.periods = _whole("control_step_s", control_step_s, "PD periods 1/pd.rate_hz", p.pd.period_s)
        self.dt = self.periods * p.pd.period_s
        number("episode_s", episode_s, "s", high=EPISODE_MAX_S)
        self.max_steps = _whole("episode_s", episode_s, "control steps control_step_s", self.dt)
        self.clock_period_s = number("clock_period_s", clock_period_s, "s", low_open=True)
        self.energy_cost_mps_per_w = number("energy_cost_mps_per_w", energy_cost_mps_per_w, "(m/s)/W")
        self.reset_noise = number("reset_noise", reset_noise, "rad", high=1.0)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(
                f"render_mode = {render_mode!r}: valid None or {', '.join(self.metadata['render_modes'])}"
            )
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1 / self.dt)}
        self.randomisation = Randomisation(p, randomize)
        self.start_pose = np.asarray(start_pose, dtype=float)
        self.plant = TwinPlant(p)
        self.pool_half_m = self.plant.model.geom(POOL_FLOOR).size[:2].copy()
        g = p.geometry
        margin_m = (g.central_length_m + g.rear_length_m + g.front_length_m) / 2  # the whole swimmer inside
        self._inside_m = (self.pool_half_m - margin_m).tolist()  # where the central link may go, m (x, y)
        self.limit_rad = commandable_limit(p)
        if action_mode == "voltage":
            v = p.motor.voltage_v
            self.action_space = gym.spaces.Box(-v, v, shape=(2,), dtype=np.float32)
        else:
            self.action_space = gym.spaces.Box(-self.limit_rad, self.limit_rad, shape=(2,), dtype=np.float32)
        self.rate_bound = RATE_BOUND * p.motor.no_load_speed_rad_s
        self._setup_task()
        low, high = self._observation_bounds()
        self.observation_space: gym.spaces.Box = gym.spaces.Box(
            low.astype(np.float32), high.astype(np.float32), dtype=np.float32
        )
        self.observation_names = (*SENSOR_NAMES, *self.TASK_NAMES)  # each entry's name, unit in its suffix
        self._low, self._high = (b.astype(float) for b in (self.observation_space.low, self.observation_space.high))
        self._buffer = np.zeros(len(low))  # the observation, built in place at every step
        self._last_readings = [0.0, 0.0]  # the encoders at the last step's end, rad
        self._view: TopView | None = None
        self._drawn: dict[str, float] = {}

    def _check_keywords(self, dotted: Mapping[str, Any]) -> None:
        for key in dotted:
            if "." not in key:
                valid = ", ".join((*OWN_KEYWORDS, *self.TASK_KEYWORDS))
                raise ConfigError(
                    f"unknown keyword argument {key!r}: valid are the environment's own ({valid}) and dotted "
                    "parameter paths (hydro.C_D=...)"
                )

    # -- the observation: the robot's sensors and the motion capture, then the task's part ----------------
    def _sensor_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the encoders (rad; the joint range seen from the encoders' zeros) and their rates
        (rad/s), the clock's sin and cos, and the newest mocap sample's age (s, at most the episode)."""
        g = self.params.geometry
        angle = g.joint_limit_rad + max(abs(g.rear_joint_zero_rad), abs(g.front_joint_zero_rad))
        high = np.array([angle, angle, self.rate_bound, self.rate_bound, 1.0, 1.0, self.max_steps * self.dt])
        low = -high
        low[-1] = 0.0
        return low, high

    def _observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        s_low, s_high = self._sensor_bounds()
        t_low, t_high = self._task_bounds()
        return np.concatenate([s_low, t_low]), np.concatenate([s_high, t_high])

    def _setup_task(self) -> None:
        """The task's own settings, once the parameters and the plant are made (none by default)."""

    def _task_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _task_observation(self) -> tuple[float, ...]:
        """The task's part of the observation, in the order of TASK_NAMES."""
        raise NotImplementedError

    def _observation(self) -> np.ndarray:
        plant, dt, out = self.plant, self.dt, self._buffer
        now = plant.time_s()
        rear, front = readings = plant.encoder.read(plant.joint_angles()).tolist()
        last_rear, last_front = self._last_readings
        rates = ((rear - last_rear) / dt, (front - last_front) / dt) if self._steps else (0.0, 0.0)
        self._last_readings = readings
        phase = 2 * math.pi * now / self.clock_period_s
        captured = self.mocap.newest()[0]
        age = now - captured if captured > -math.inf else now
        out[:] = (rear, front, *rates, math.sin(phase), math.cos(phase), age, *self._task_observation())
        out.clip(self._low, self._high, out=out)  # the space's float32 bounds, exactly, as float64
        return out.astype(np.float32)

    # -- the reward: the task's less the electrical power's cost -------------------------------------------
    def _task_reward(self, pose0: np.ndarray, pose1: np.ndarray) -> tuple[float, dict[str, Any]]:
        raise NotImplementedError

    def _task_terminated(self) -> dict[str, Any]:
        """The task's own reasons to end an episode (info entries), none by default."""
        return {}

    # -- the Gymnasium interface ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        if self.randomisation.ranges:
            params = self.randomisation.draw(rng)
            self.plant.write_water(params)
            self._drawn = {path: float(config.get(params, path)) for path in self.randomisation.ranges}
        n = self.reset_noise
        shape = rng.uniform(-n, n, size=2)
        pose = self.start_pose + [0.0, 0.0, rng.uniform(-n, n)]
        settings = dataclasses.replace(self.plant.params.mocap, seed=int(rng.integers(2**63 - 1)))
        self.mocap = MocapFeed(settings, self.start_pose)
        self.plant.reset(pose=pose, shape=shape)
        self._steps, self._last_readings, self._over = 0, [0.0, 0.0], False
        self._reset_task()
        return self._observation(), self._info(self.plant.pose(), 0.0, 0.0, {})

    def _reset_task(self) -> None:
        """The task's state at the start of an episode (none by default)."""

    def step(self, action):
        if self._over:
            raise RuntimeError("step() after the episode ended (terminated or truncated): call reset() first")
        plant = self.plant
        action = np.asarray(action, dtype=float).reshape(2)
        if self.action_mode == "voltage":
            plant.set_voltage(action)  # clipped to the supply
        else:
            plant.set_reference(HeldTarget(np.clip(action, -self.limit_rad, self.limit_rad), self.dt))
        t0, pose0, energy0 = plant.time_s(), plant.pose(), plant.energies_j().tolist()
        ended: dict[str, Any] = {}
        try:
            plant.advance(self.dt, record_every=self.periods)
        except SimulationDiverged as exc:
            ended["diverged"] = str(exc)
        self._steps += 1
        pose1, energy1 = plant.pose(), plant.energies_j().tolist()
        power = (energy1[0] + energy1[1] - energy0[0] - energy0[1]) / self.dt
        if "diverged" in ended:  # MuJoCo has reset the state: nothing of it is the swimmer's
            reward, terms = 0.0, {}
        else:
            self.mocap.feed(t0, pose0, plant.time_s(), pose1)
            task, terms = self._task_reward(pose0, pose1)
            reward = task - self.energy_cost_mps_per_w * power
            x, y, _ = pose1.tolist()
            if abs(x) > self._inside_m[0] or abs(y) > self._inside_m[1]:
                ended["left_pool"] = True
            ended.update(self._task_terminated())
        terminated = bool(ended)
        truncated = not terminated and self._steps >= self.max_steps
        self._over = terminated or truncated
        info = self._info(pose1, power, energy1[0] + energy1[1], {**terms, **ended})
        return self._observation(), reward, terminated, truncated, info

    def _info(self, pose: np.ndarray, power_w: float, energy_j: float, extra: dict[str, Any]) -> dict[str, Any]:
        """The truth, which the observation does not show, and the step's figures: the time (s), the central
        link's pose (x m, y m, heading rad) and world velocity (m/s, m/s, rad/s), the true joint angles (rad),
        the motors' voltages (V), their electrical power over the step (W) and energy since the reset (J), the
        capture time of the newest motion-capture sample received (s) and the parameters drawn at the reset;
        every array and dict new (Gymnasium's rule: a caller may keep them)."""
        plant, d = self.plant, self.plant.data
        return {
            "time_s": plant.time_s(),
            "pose": pose,
            "velocity": d.qvel.take(plant.pose_dof),
            "joint_angles_rad": plant.joint_angles(),
            "voltage_v": d.ctrl.take(plant.act),
            "electrical_power_w": power_w,
            "electrical_energy_j": energy_j,
            "mocap_capture_t_s": self.mocap.newest()[0],
            "randomized": dict(self._drawn),
            **extra,
        }

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._view is None:
            self._view = TopView(self.plant.model, *FRAME_SIZE)
        return self._view.frame(self.plant.data, self.plant.pose()[:2])

    def close(self) -> None:
        if self._view is not None:
            self._view.close()
            self._view = None
        self.__dict__.pop("plant", None)  # the model, its data and the compiled loop's views with it
        super().close()
