"""The event-triggered path follower (docs/design.md §7): translation primitives while the swimmer keeps to
its path, rotation primitives after an event, decided only when a primitive ends, from motion capture; or,
steering, a gait of the steering family chosen at every cycle by line-of-sight guidance (§7.6)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np

from controllers.estimator import CycleMeanEstimator
from controllers.measurement import Actuation, PoseMeasurements
from controllers.params import Follow
from controllers.path import Path
from controllers.primitives import ROTATION_PREFIX, STEERING_PREFIX, Primitive
from twin.se2 import compose, wrap

EVENT_KINDS = ("segment", "deviation", "anticipated")
# steering's largest intercept of the path: the line of sight's angle to the segment is held within it, so that a
# swimmer far off turns toward the path at 45 degrees rather than across it (its turning circle is ~0.3 m)
STEER_INTERCEPT_RAD = math.pi / 4
# steering turns on the spot, with the rotation primitives from the family's anchor, while the course is further off
# than this: a turn swum at the family's largest rate runs along a circle of ~0.3 m, and its arc carries the swimmer
# off; a rotation turns as fast and hardly moves (docs/design.md §7.6)
STEER_ROTATE_RAD = math.radians(10)


def deviation_event(error_m: float, error_rate_m_s: float, threshold_m: float) -> bool:
    """The paper's trigger: outside the band (|e| >= e_th) and moving away from the path (e * de/dt > 0)."""
    return abs(error_m) >= threshold_m and error_m * error_rate_m_s > 0


class PrimitiveRecord(TypedDict):
    """A primitive run whole: its role, its start and end (s) and the segment active while it ran."""

    name: str
    t_start_s: float
    t_end_s: float
    segment: int


class RunningRecord(TypedDict):
    """The primitive under way, not ended yet."""

    name: str
    t_start_s: float
    segment: int


class EventRecord(TypedDict):
    """An event: when (s), which kind (EVENT_KINDS), the estimated e (m) and cycle-mean position (m) then."""

    t_s: float
    kind: str
    error_m: float
    segment: int
    x_m: float
    y_m: float


class EvaluationRecord(TypedDict):
    """A deviation evaluation: the estimated e (m) and de/dt (m/s) it judged."""

    t_s: float
    error_m: float
    error_rate_m_s: float
    segment: int


class EstimateRecord(TypedDict):
    """The belief at a primitive's end: the cycle-mean pose (x m, y m, yaw rad) and e (m)."""

    t_s: float
    pose: np.ndarray
    error_m: float
    segment: int


@dataclass
class FollowLog:
    """What happened in a run, in the controller's view."""

    primitives: list[PrimitiveRecord] = field(default_factory=list)
    events: list[EventRecord] = field(default_factory=list)
    evaluations: list[EvaluationRecord] = field(default_factory=list)
    estimates: list[EstimateRecord] = field(default_factory=list)
    running: RunningRecord | None = None
    reached_end: bool = False
    stalled: bool = False  # no progress along the path over follow.stall_primitives primitives


class EventTriggeredFollower:
    """Runs primitives on a plant until the swimmer passes the end of the path or the time limit.

    The point it regulates is the swimmer's cycle-mean position (the centre of the central link's wobble),
    estimated by :class:`CycleMeanEstimator`; e is its signed distance to the active segment's line. A
    segment event fires at the end of the primitive in which the estimate passes the segment's end; the
    deviation condition is evaluated every ``eval_every`` translations, and only once two translation cycles
    after the last correction have been observed (a correction waits for its effect to be measurable), so a
    slow motion capture postpones an evaluation rather than deciding on predictions alone."""

    def __init__(
        self,
        settings: Follow,
        path: Path,
        primitives: dict[str, Primitive],
        mocap: PoseMeasurements,
        observer=None,
    ):
        """The follower sees the robot only through ``plant`` (:class:`Actuation`, given to :meth:`run`) and
        ``mocap`` (its pose measurements). ``observer(follower, plant)``, if given, is called after every
        primitive (progress, live recording)."""
        self.settings, self.path, self.primitives, self.mocap = settings, path, primitives, mocap
        self.observer = observer
        self.log = FollowLog()
        self.estimator = self._estimator((0.0, 0.0, 0.0))

    def run(self, plant: Actuation, start_pose) -> FollowLog:
        """The run; ``self.log`` holds it as far as it got if it is interrupted or diverges."""
        s = self.settings
        log = self.log = FollowLog()
        start = np.asarray(start_pose, dtype=float)
        plant.reset(pose=start, shape=self.primitives["translate"].gait.start)
        self.estimator = self._estimator(start)
        self.segment, self.best_progress_m, self.since_progress = 0, 0.0, 0
        self.last_correction_s = plant.time_s()
        self._event(log, plant.time_s(), "segment")
        self._correct(plant, log)
        since_eval, entered = 0, 0
        while not log.reached_end and not log.stalled and self._time_left(plant):
            self._run(plant, log, self.steering_choice() if s.correction == "steer" else "translate")
            since_eval += 1
            if s.open_loop:
                continue
            if self.segment != entered:  # the new segment's heading, toward it if outside the band
                entered, since_eval = self.segment, 0
                self._event(log, plant.time_s(), "segment")
                self._correct(plant, log)
                continue
            rate = self._measured_rate()
            if since_eval < s.eval_every or rate is None:
                continue
            since_eval, error = 0, self.error_m()
            log.evaluations.append(
                {"t_s": plant.time_s(), "error_m": error, "error_rate_m_s": rate, "segment": self.segment}
            )
            if deviation_event(error, rate, s.threshold_m):
                self._event(log, plant.time_s(), "deviation")
                self._correct(plant, log)
            elif s.anticipate and abs(self.predicted_error_m()) >= s.threshold_m and not self._ends_within_a_window():
                self._event(log, plant.time_s(), "anticipated")
                self._correct(plant, log)
        return log

    # -- steering -----------------------------------------------------------------------------------
    def steering_choice(self) -> str:
        """The gait for the next cycle (docs/design.md §7.6): of the straight gait and the steering family, the
        one after which the straight gait's course comes nearest the course that makes good the line-of-sight
        direction over the ground, against the measured drift; while that course is more than STEER_ROTATE_RAD away,
        the rotation of the needed sense as well, if it comes nearer and no rotation is still unobserved
        (:meth:`_rotation_unobserved`). Every member starts and ends in the same shape,
        so their turns add up between cycles' ends; the line of sight aims at the active segment
        ``follow.lookahead_cycles`` straight cycles' distance ahead of the swimmer's projection on it."""
        straight = self.primitives["translate"]
        lookahead_m = self.settings.lookahead_cycles * float(np.linalg.norm(straight.net[:2]))
        intercept = float(np.clip(math.atan2(self.error_m(), lookahead_m), -STEER_INTERCEPT_RAD, STEER_INTERCEPT_RAD))
        ground = self.path.heading(self.segment) - intercept
        course = self._course_for(ground)
        heading = self.cycle_end_yaw() + math.atan2(straight.net[1], straight.net[0])  # the straight gait's course

        needed = float(wrap(course - heading))
        candidates = self.swimming
        rotation = "rotate_left" if needed > 0 else "rotate_right"
        if abs(needed) > STEER_ROTATE_RAD and rotation in self.primitives and not self._rotation_unobserved():
            candidates += (rotation,)  # too far round to swim: turn on the spot, where that comes nearer

        def miss(name: str) -> float:
            return abs(float(wrap(heading + self.primitives[name].net[2] - course)))

        return min(candidates, key=miss)

    def as_next(self, name: str) -> Primitive:
        """The primitive ``name`` as it would run next: after the last one run (Primitive.after)."""
        previous = self.estimator.history[-1].primitive.name if self.estimator.history else None
        return self.primitives[name].after(previous)

    def _rotation_unobserved(self) -> bool:
        """Whether a rotation on the spot has run whose motion-capture samples are still too few and still to come:
        its turn is then only predicted, so another is not decided on that prediction (without this rule a late
        motion capture starts with two rotations in a row, and two the other way; docs/design.md §7.6)."""
        return any(
            run.primitive.name.startswith(ROTATION_PREFIX) and not (run.observed or run.final)
            for run in self.estimator.history
        )

    def cycle_end_yaw(self) -> float:
        """The estimated yaw at the last primitive's end (rad): the centred cycle mean's, less its offset from the
        pose at a cycle's end; before any primitive, the start's (the centre is then the straight gait's mean)."""
        if not self.estimator.history:
            return float(self.centre()[2] - self.primitives["translate"].mean_pose[2])
        return float(self.centre()[2]) + self.estimator.history[-1].primitive.end_yaw_from_centre_rad

    def turn_in_m(self) -> float:
        """How far before the active segment's end steering turns onto the next (m; negative: after it), for the
        two parts of the turn (docs/design.md §7.6). The part it swims (with rotations on the spot, only the last
        STEER_ROTATE_RAD of it) runs along the swimmer's turning circle (its speed over the ground along the
        segment, the family's largest turn per cycle in the sense needed), which meets both courses through the
        water (each crabbing against the measured drift) this far before the corner. The part it rotates on the
        spot takes time, in which the measured drift carries the swimmer; it starts where that drift brings it
        onto the next segment's line, at most half the shorter segment's length from the corner. 0 to rotate, or
        on the last segment."""
        if self.settings.correction != "steer" or self.segment >= self.path.n_segments - 1:
            return 0.0
        along, after = self.path.heading(self.segment), self.path.heading(self.segment + 1)
        drift = self.estimator.drift_mps
        ground_mps = self.swim_speed_mps() + float(drift @ (math.cos(along), math.sin(along)))
        turn = float(wrap(self._course_for(after) - self._course_for(along)))
        rate = max(math.copysign(1.0, turn) * float(self.primitives[n].net[2]) for n in self.swimming)  # per cycle
        if rate <= 0.0:
            return 0.0
        rotation = self.primitives.get("rotate_left" if turn > 0 else "rotate_right")
        swum = abs(turn) if rotation is None else min(abs(turn), STEER_ROTATE_RAD)
        circle_m = max(ground_mps, 0.0) * self.primitives["translate"].period_s / rate * math.tan(swum / 2)
        if rotation is None or abs(turn) <= STEER_ROTATE_RAD:
            return circle_m
        carried = drift * (abs(turn) - STEER_ROTATE_RAD) / abs(float(rotation.net[2])) * rotation.period_s
        across_next = -math.sin(after) * carried[0] + math.cos(after) * carried[1]  # m, left of the next segment
        shift = -across_next / math.sin(float(wrap(after - along)))
        limit = 0.5 * min(self.path.length(self.segment), self.path.length(self.segment + 1))
        return circle_m + float(np.clip(shift, -limit, limit))

    @property
    def swimming(self) -> tuple[str, ...]:
        """The primitives that swim along the path: the translation, and when steering its family."""
        return tuple(n for n in self.primitives if n == "translate" or n.startswith(STEERING_PREFIX))

    # -- the belief ---------------------------------------------------------------------------------
    def centre(self) -> np.ndarray:
        """The estimated cycle-mean pose now (x m, y m, yaw rad)."""
        return self.estimator.now()

    def error_m(self) -> float:
        """The estimated e now: the cycle-mean position's signed distance to the active segment's line."""
        return float(self.path.cross_track(self.segment, self.centre()[:2]))

    def predicted_error_m(self) -> float:
        """The e expected at the next evaluation if translation goes on: the cycle mean moved on by
        ``eval_every`` translation cycles (their turn included) and carried by the measured drift, m."""
        translate, pose = self.primitives["translate"], self.centre()
        for _ in range(self.settings.eval_every):
            pose = compose(compose(pose, translate.half_step), translate.half_step)
        pose[:2] += self.estimator.drift_mps * self.window_s()
        return float(self.path.cross_track(self.segment, pose[:2]))

    def course_rad(self) -> float:
        """The direction a translation started now would swim in, rad from world x."""
        return float(self.centre()[2]) + self.primitives["translate"].course_rad

    def _measured_rate(self) -> float | None:
        """de/dt (m/s) fitted to the measured cycle means of the translations since the last correction (at
        most ``eval_every`` + 1 of them); None until two have been observed."""
        t, poses = self.estimator.observed_since(self.last_correction_s, self.swimming)
        if len(t) < 2:
            return None
        t, poses = t[-(self.settings.eval_every + 1) :], poses[-(self.settings.eval_every + 1) :]
        return float(np.polyfit(t, self.path.cross_track(self.segment, poses[:, :2]), 1)[0])

    # -- internals ----------------------------------------------------------------------------------
    def _estimator(self, start_pose) -> CycleMeanEstimator:
        """A new belief from ``start_pose``; steering chains its cycle means by the exact step (docs/design.md §6.3)."""
        s = self.settings
        steer = s.correction == "steer"
        return CycleMeanEstimator(self.mocap, self.primitives["translate"], start_pose, s.eval_every, exact_steps=steer)

    def _time_left(self, plant) -> bool:
        return plant.time_s() + self.primitives["translate"].period_s <= self.settings.time_limit_s + 1e-9

    def _event(self, log: FollowLog, t: float, kind: str) -> None:
        centre = self.centre()
        log.events.append(
            {
                "t_s": t,
                "kind": kind,
                "error_m": self.error_m(),
                "segment": self.segment,
                "x_m": float(centre[0]),
                "y_m": float(centre[1]),
            }
        )

    def _ends_within_a_window(self) -> bool:
        """Whether the path's end comes before the next evaluation (translation steps of one window on),
        where a prediction for that evaluation no longer applies."""
        last = self.path.n_segments - 1
        window_m = self.settings.eval_every * float(np.linalg.norm(self.primitives["translate"].net[:2]))
        left_m = self.path.length(last) - float(self.path.along(last, self.centre()[:2]))
        return self.segment == last and left_m < window_m

    def window_s(self) -> float:
        """The time between two evaluations when no event fires, s."""
        return self.settings.eval_every * self.primitives["translate"].period_s

    def lead_rad(self) -> float:
        """How much a correction aims short of its target heading: a translation turns by its own net
        rotation every cycle (the prototype's asymmetries), so the swimmer is aimed at the target less half
        an evaluation window's turn, and its mean course over the window is the target."""
        return 0.5 * self.settings.eval_every * float(self.primitives["translate"].net[2])

    def _goal_rad(self) -> float:
        """The direction over the ground to make good after an event, from the estimate now: toward the path
        at ``follow.intercept_rad`` to the segment when outside the band, along the segment inside it."""
        error, along = self.error_m(), self.path.heading(self.segment)
        if abs(error) >= self.settings.threshold_m:
            return along - math.copysign(self.settings.intercept_rad, error)
        return along

    def swim_speed_mps(self) -> float:
        """The translation's speed through the water, m/s."""
        translate = self.primitives["translate"]
        return float(np.linalg.norm(translate.net[:2])) / translate.period_s

    def _course_for(self, ground_rad: float) -> float:
        """The course through the water that makes good ``ground_rad`` over the ground against the measured
        drift (the crab angle), rad."""
        drift = self.estimator.drift_mps
        across = -math.sin(ground_rad) * drift[0] + math.cos(ground_rad) * drift[1]
        return ground_rad - math.asin(float(np.clip(across / self.swim_speed_mps(), -1.0, 1.0)))

    def _correct(self, plant, log: FollowLog) -> None:
        """Rotation primitives of one sense until the course over the ground (crabbing against the measured
        drift) points at the goal (:meth:`_goal_rad`, less the lead against the translation's own turn), renewed
        from the estimate after each rotation, within tolerance (or half a rotation). A correction never
        turns back: an overshoot is left to the next evaluation, which sees it measured. Steering corrects at
        every cycle (:meth:`steering_choice`), so there an event starts nothing: it is logged only."""
        if self.settings.correction == "steer":
            return

        def miss_rad() -> float:
            return float(wrap(self._course_for(self._goal_rad()) - self.lead_rad() - self.course_rad()))

        miss = miss_rad()
        sense = math.copysign(1.0, miss)
        name = "rotate_left" if sense > 0 else "rotate_right"
        enough = max(self.settings.heading_tolerance_rad, abs(self.primitives[name].net[2]) / 2)
        for _ in range(self.settings.max_rotations):
            if sense * miss <= enough or not self._time_left(plant):
                break
            self._run(plant, log, name)
            if log.reached_end or log.stalled:
                break
            miss = miss_rad()
        self.last_correction_s = plant.time_s()

    def _run(self, plant, log: FollowLog, name: str) -> None:
        """One primitive, whole; then the mocap samples it produced, the new belief, segment bookkeeping."""
        prim = self.as_next(name)
        t_start = plant.time_s()
        log.running = {"name": name, "t_start_s": t_start, "segment": self.segment}
        plant.set_reference(prim.gait)
        plant.advance(prim.period_s)
        log.running = None
        t_end = plant.time_s()
        self.estimator.add(prim, t_start, t_end)
        log.primitives.append({"name": name, "t_start_s": t_start, "t_end_s": t_end, "segment": self.segment})
        path, xy = self.path, self.centre()[:2]
        while (
            self.segment < path.n_segments - 1
            and path.along(self.segment, xy) >= path.length(self.segment) - self.turn_in_m()
        ):
            self.segment += 1
        last = path.n_segments - 1
        log.reached_end = bool(self.segment == last and path.along(last, xy) >= path.length(last))
        log.estimates.append({"t_s": t_end, "pose": self.centre(), "error_m": self.error_m(), "segment": self.segment})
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
        return done + float(np.clip(path.along(i, self.centre()[:2]), 0.0, path.length(i)))
