"""PurcellPathFollow-v0: follow a path, one of the follower's scenarios by name or given waypoints
(controllers.path), seeing the float only through the simulated 10 Hz motion capture; the reward is the cycle
mean's progress along the path less its distance from it and the motors' electrical power's cost (docs/design.md
§11)."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np

from controllers.path import Path, load_path
from purcell_twin.envs.base import SPEED_BOUND_MPS, TwinEnv
from purcell_twin.envs.settings import number
from twin.errors import ConfigError

PROGRESS_WEIGHT = 1.0  # reward per m/s of progress along the path
ERROR_COST_PER_S = 1.0  # reward lost per m of the cycle mean's distance from the path, per s: 1 cm costs 1 cm/s


def locate(path: Path, xy: np.ndarray) -> tuple[float, float, int, bool]:
    """A point against a polyline: its signed distance to the nearest segment (m, positive to its left), its
    progress along the path (m, the arc length to its projection on that segment), the segment and whether
    it lies past the path's end."""
    errors = np.array([float(path.segment_error(i, xy)) for i in range(path.n_segments)])
    i = int(np.argmin(np.abs(errors)))
    along = float(path.along(i, xy))
    before = sum(path.length(k) for k in range(i))
    last = i == path.n_segments - 1
    return float(errors[i]), before + min(max(along, 0.0), path.length(i)), i, last and along >= path.length(i)


class PurcellPathFollowEnv(TwinEnv):
    """Observation (float32): the encoders' readings (rad) and rates (rad/s), the clock's sin and cos, the
    newest motion-capture sample's age (s), then from the motion capture alone: that sample's signed distance
    from the path (m), its heading against the nearest segment's (cos, sin), the float's velocity from the two
    newest samples along and across that segment (m/s) and its yaw rate (rad/s), the mean position of the
    samples of the last clock period (the cycle mean, averaging the gait's wobble away) as its distance from
    the path (m) and its distance still to go along the path (m). ``info`` holds the truth.

    Reward: ``progress_weight`` times the true cycle mean's progress along the path (m/s), less
    ``error_cost_per_s`` times its distance from the path (m) and the motors' power's cost. The cycle mean is
    the mean of the true position at the step ends over the last clock period. The episode ends (terminated)
    when the cycle mean passes the path's end. Keyword arguments: those of :class:`TwinEnv`, and ``path`` (a
    scenario, ``straight``, ``inclined`` or ``combined``, a .csv/.toml waypoint file, or waypoints
    [[x, y], ...] in m; default ``straight``), ``progress_weight`` (1) and ``error_cost_per_s`` (1, 1/s); the
    swimmer starts at the first waypoint heading along world +x, as the follower puts it."""

    TASK_KEYWORDS = ("path", "progress_weight", "error_cost_per_s")
    TASK_NAMES = (
        "path_error_m",
        "heading_cos",
        "heading_sin",
        "velocity_along_mps",
        "velocity_across_mps",
        "yaw_rate_rad_s",
        "cycle_mean_error_m",
        "to_go_m",
    )

    def __init__(
        self,
        *,
        path: str | Sequence[Sequence[float]] = "straight",
        progress_weight: float = PROGRESS_WEIGHT,
        error_cost_per_s: float = ERROR_COST_PER_S,
        **kwargs,
    ):
        task: dict[str, Any]
        if isinstance(path, str):
            task = {"follow.path": path}
        else:
            task = {"follow.path": "waypoints", "follow.waypoints": tuple(tuple(map(float, p)) for p in path)}
        if "start_pose" in kwargs:
            raise ConfigError("start_pose: the path's first waypoint is the start (heading along world +x)")
        self.progress_weight = number("progress_weight", progress_weight, "")
        self.error_cost_per_s = number("error_cost_per_s", error_cost_per_s, "1/s")
        super().__init__(task_overrides=task, **kwargs)

    def _setup_task(self) -> None:
        self.path = load_path(self.params.follow)
        self.start_pose = np.array([*self.path.points[0], 0.0])
        self.total_m = sum(self.path.length(i) for i in range(self.path.n_segments))
        self.window = max(1, round(self.clock_period_s / self.dt))  # step ends per cycle mean

    def _task_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        reach = 2 * float(np.hypot(*self.pool_half_m))  # no two points of the pool are farther apart
        high = np.array([reach, 1.0, 1.0, SPEED_BOUND_MPS, SPEED_BOUND_MPS, self.rate_bound, reach, self.total_m])
        low = -high
        low[-1] = 0.0
        return low, high

    def _task_observation(self) -> tuple[float, ...]:
        _, pose, velocity = self.mocap.newest()
        error, _, segment, _ = locate(self.path, pose[:2])
        heading = self.path.heading(segment)
        c, s = math.cos(heading), math.sin(heading)
        mean_error, progress, _, _ = locate(self.path, self.mocap.window_mean(self.plant.time_s(), self.clock_period_s))
        vx, vy, yaw_rate = velocity.tolist()
        turn = pose[2] - heading
        return (
            error,
            math.cos(turn),
            math.sin(turn),
            c * vx + s * vy,
            -s * vx + c * vy,
            yaw_rate,
            mean_error,
            self.total_m - progress,
        )

    def _reset_task(self) -> None:
        self._positions: deque[np.ndarray] = deque(maxlen=self.window)
        self._positions.append(self.plant.pose()[:2])
        self._progress = locate(self.path, self._positions[0])[1]
        self._past_end = False

    def _task_reward(self, pose0: np.ndarray, pose1: np.ndarray) -> tuple[float, dict]:
        self._positions.append(pose1[:2])
        cycle_mean = np.mean(self._positions, axis=0)
        error, progress, _, self._past_end = locate(self.path, cycle_mean)
        rate = (progress - self._progress) / self.dt
        self._progress = progress
        reward = self.progress_weight * rate - self.error_cost_per_s * abs(error)
        return reward, {"cycle_mean_xy": cycle_mean, "cycle_mean_error_m": error, "progress_m": progress}

    def _task_terminated(self) -> dict:
        return {"reached_end": True} if self._past_end else {}
