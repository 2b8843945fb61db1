"""The event-triggered path follower (DESIGN section 5): translation primitives while the swimmer keeps to
its path, rotation primitives after an event, decided only when a primitive ends, from motion capture."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controllers.path import Path
from controllers.primitives import Primitive
from twin.mocap import MotionCapture
from twin.params import Follow
from twin.se2 import compose, wrap


def deviation_event(error_m: float, error_rate_m_s: float, threshold_m: float) -> bool:
    """The paper's trigger: outside the band (|e| >= e_th) and moving away from the path (e * de/dt > 0)."""
    return abs(error_m) >= threshold_m and error_m * error_rate_m_s > 0


def estimate_end_pose(
    t_capture: np.ndarray, poses: np.ndarray, t_start: float, primitive: Primitive, start_guess: np.ndarray
) -> np.ndarray:
    """The pose at the end of a primitive from the samples received during it: the start pose that best
    explains the samples given the primitive's measured in-cycle motion (yaw by circular mean, position by
    mean), composed with the primitive's net motion. With no samples, dead reckoning from ``start_guess``."""
    if len(t_capture) == 0:
        return compose(start_guess, primitive.net)
    expected = primitive.at(t_capture - t_start)
    yaw = math.atan2(np.mean(np.sin(poses[:, 2] - expected[:, 2])), np.mean(np.cos(poses[:, 2] - expected[:, 2])))
    yaw += 2 * np.pi * np.round((start_guess[2] - yaw) / (2 * np.pi))  # keep the heading unwrapped
    c, s = math.cos(yaw), math.sin(yaw)
    offset = np.c_[c * expected[:, 0] - s * expected[:, 1], s * expected[:, 0] + c * expected[:, 1]]
    xy = np.mean(poses[:, :2] - offset, axis=0)
    return compose(np.array([xy[0], xy[1], yaw]), primitive.net)


@dataclass
class FollowLog:
    """What happened in a run, in the controller's view."""

    primitives: list[dict] = field(default_factory=list)  # {name, t_start_s, t_end_s, segment}
    events: list[dict] = field(default_factory=list)  # {t_s, kind, error_m, segment}
    evaluations: list[dict] = field(default_factory=list)  # {t_s, error_m, error_rate_m_s, segment}
    estimates: list[np.ndarray] = field(default_factory=list)  # pose estimate at each primitive end
    reached_end: bool = False
    stalled: bool = False  # no progress along the path over follow.stall_primitives primitives


class EventTriggeredFollower:
    """Runs primitives on a plant until the swimmer passes the end of the path or the time limit."""

    def __init__(
        self, settings: Follow, path: Path, primitives: dict[str, Primitive], mocap: MotionCapture, observer=None
    ):
        """``observer(follower, plant)``, if given, is called after every primitive (progress, live
        recording)."""
        self.settings, self.path, self.primitives, self.mocap = settings, path, primitives, mocap
        self.observer = observer
        self.log = FollowLog()
        translate = primitives["translate"]
        # direction of travel of the translation primitive relative to the swimmer's orientation
        self.course_offset_rad = math.atan2(translate.net[1], translate.net[0]) - translate.mean_yaw_rad

    def run(self, plant, start_pose) -> FollowLog:
        """The run; ``self.log`` holds it as far as it got if it is interrupted or diverges."""
        s, path = self.settings, self.path
        log = self.log = FollowLog()
        start = np.asarray(start_pose, dtype=float)
        plant.reset(pose=start, shape=self.primitives["translate"].gait.start)
        self.estimate, self.segment, self.last_primitive = start.copy(), 0, "translate"
        self.best_progress_m, self.since_progress = 0.0, 0
        self._event(log, plant.time_s(), "segment")
        self._rotate_to(plant, log, path.heading(0))
        since_eval, evaluated_segment = 0, 0
        while not log.reached_end and not log.stalled and self._time_left(plant):
            self._run(plant, log, "translate")
            since_eval += 1
            if s.open_loop or since_eval < s.eval_every:
                continue
            since_eval = 0
            error = float(path.cross_track(self.segment, self.estimate[:2]))
            rate = self._error_rate(log)
            log.evaluations.append(
                {"t_s": plant.time_s(), "error_m": error, "error_rate_m_s": rate, "segment": self.segment}
            )
            if self.segment != evaluated_segment:  # the new segment's heading, toward it if outside the band
                evaluated_segment = self.segment
                self._event(log, plant.time_s(), "segment")
                outside = abs(error) >= s.threshold_m
                self._rotate_to(plant, log, self._intercept_heading(error) if outside else path.heading(self.segment))
            elif deviation_event(error, rate, s.threshold_m):
                self._event(log, plant.time_s(), "deviation")
                self._rotate_to(plant, log, self._intercept_heading(error))
        return log

    # -- internals ----------------------------------------------------------------------------------
    def _time_left(self, plant) -> bool:
        return plant.time_s() + self.primitives["translate"].period_s <= self.settings.time_limit_s + 1e-9

    def _error_rate(self, log: FollowLog) -> float:
        """de/dt from the estimates at the ends of the last two primitives (same phase of the gait)."""
        if len(log.primitives) < 2:
            return 0.0
        (p0, p1), dt = log.estimates[-2:], log.primitives[-1]["t_end_s"] - log.primitives[-2]["t_end_s"]
        return float((self.path.cross_track(self.segment, p1[:2]) - self.path.cross_track(self.segment, p0[:2])) / dt)

    def _event(self, log: FollowLog, t: float, kind: str) -> None:
        error = float(self.path.cross_track(self.segment, self.estimate[:2]))
        log.events.append(
            {
                "t_s": t,
                "kind": kind,
                "error_m": error,
                "segment": self.segment,
                "x_m": float(self.estimate[0]),
                "y_m": float(self.estimate[1]),
            }
        )

    def _heading(self) -> float:
        """The course a translation primitive started now would take, from the current estimate."""
        return self.primitives[self.last_primitive].orientation(self.estimate[2]) + self.course_offset_rad

    def _intercept_heading(self, error_m: float) -> float:
        """Target after a deviation: the segment heading turned toward the path by the intercept angle;
        if the swimmer already points that way and still moves away (a current, a drift), by one intercept
        more than it does now, at most square to the path."""
        s, seg = self.settings, self.path.heading(self.segment)
        toward = -math.copysign(1.0, error_m) * float(wrap(self._heading() - seg))
        angle = s.intercept_rad if toward < s.intercept_rad - s.heading_tolerance_rad else toward + s.intercept_rad
        return seg - math.copysign(min(angle, math.pi / 2), error_m)

    def _rotate_to(self, plant, log: FollowLog, target_rad: float) -> None:
        """Rotation primitives toward the target heading until it is within tolerance (or half a step)."""
        for _ in range(self.settings.max_rotations):
            miss = float(wrap(target_rad - self._heading()))
            name = "rotate_left" if miss > 0 else "rotate_right"
            step = abs(self.primitives[name].net[2])
            if abs(miss) <= max(self.settings.heading_tolerance_rad, step / 2) or not self._time_left(plant):
                return
            self._run(plant, log, name)
            if log.reached_end or log.stalled:
                return

    def _run(self, plant, log: FollowLog, name: str) -> None:
        """One primitive, whole; then the mocap samples it produced, a new estimate, segment bookkeeping."""
        prim = self.primitives[name]
        t_start = plant.time_s()
        plant.set_reference(prim.gait)
        plant.advance(prim.period_s)
        t_end = plant.time_s()
        traj = plant.trajectory()
        self.mocap.observe(traj.t, traj.pose)
        t_cap, poses = self.mocap.received(t_end, since_s=t_start)
        self.estimate = estimate_end_pose(t_cap, poses, t_start, prim, self.estimate)
        self.last_primitive = name
        log.primitives.append({"name": name, "t_start_s": t_start, "t_end_s": t_end, "segment": self.segment})
        log.estimates.append(self.estimate.copy())
        path, xy = self.path, self.estimate[:2]
        while self.segment < path.n_segments - 1 and path.along(self.segment, xy) >= path.length(self.segment):
            self.segment += 1
        last = path.n_segments - 1
        log.reached_end = bool(self.segment == last and path.along(last, xy) >= path.length(last))
        self._note_progress(log)
        if self.observer is not None:
            self.observer(self, plant)

    def _note_progress(self, log: FollowLog) -> None:
        """Stalled: the estimated progress has not passed its best by follow.tolerance_m for
        follow.stall_primitives primitives (a counter-current, a swimmer that only turns)."""
        progress = self.progress_m()
        if progress > self.best_progress_m + self.settings.tolerance_m:
            self.best_progress_m, self.since_progress = progress, 0
        else:
            self.since_progress += 1
        log.stalled = self.since_progress >= self.settings.stall_primitives

    def progress_m(self) -> float:
        """Distance along the path covered so far (by the estimate), m."""
        path, i = self.path, self.segment
        done = sum(path.length(k) for k in range(i))
        return done + float(np.clip(path.along(i, self.estimate[:2]), 0.0, path.length(i)))
