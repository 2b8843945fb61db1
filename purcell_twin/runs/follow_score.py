"""A path-following run scored on the true trajectory: the cross-track error of the central link and of its
cycle mean, time in the band, events by kind, and an audit of the trigger against the truth."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypedDict

import numpy as np

from controllers.follower import EVENT_KINDS, FollowLog, PrimitiveRecord
from controllers.path import Path

# An evaluation is judged only where the truth is clear of the trigger's edges by more than the estimator's
# error: measured |e_estimated - e_true| at evaluations is 0.1-0.6 cm with 2 mm mocap noise and up to 2 cm
# with 3 s delay (prediction over one and a half primitives), de/dt within 0.5 mm/s.
AUDIT_MARGIN_M = 0.02
AUDIT_MARGIN_M_S = 0.001


def active_segments(log: FollowLog, t: np.ndarray) -> np.ndarray:
    """The segment active at each time: that of the primitive running then (the first before any), the
    unfinished one of a stopped run included."""
    segment = np.zeros(len(t), dtype=int)
    for prim in log.primitives:
        segment[(t > prim["t_start_s"] + 1e-9) & (t <= prim["t_end_s"] + 1e-9)] = prim["segment"]
    if log.running is not None:
        segment[t > log.running["t_start_s"] + 1e-9] = log.running["segment"]
    return segment


def true_errors(path: Path, log: FollowLog, t: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cross-track error (m) of every recorded sample to the segment (its ends included) active when it was
    taken, and that segment's index."""
    segment = active_segments(log, t)
    error = np.empty(len(t))
    for i in np.unique(segment):
        mask = segment == i
        error[mask] = path.segment_error(int(i), pose[mask, :2])
    return error, segment


def primitive_means(
    log: FollowLog, t: np.ndarray, pose: np.ndarray
) -> tuple[list[PrimitiveRecord], np.ndarray, np.ndarray]:
    """The true cycle mean of every primitive run whole: the time-average of the position over it (which
    cancels its wobble), placed at its middle; those primitives, their mid-times (s) and means (x, y) in m."""
    whole, mids, means = [], [], []
    for prim in log.primitives:
        inside = (t >= prim["t_start_s"] - 1e-9) & (t <= prim["t_end_s"] + 1e-9)
        if np.count_nonzero(inside) < 2 or t[inside][-1] < prim["t_end_s"] - 1e-6:
            continue
        span = t[inside][-1] - t[inside][0]
        whole.append(prim)
        mids.append(0.5 * (prim["t_start_s"] + prim["t_end_s"]))
        means.append(np.trapezoid(pose[inside, :2], t[inside], axis=0) / span)
    return whole, np.array(mids), np.array(means).reshape(-1, 2)


def cycle_mean_track(t: np.ndarray, pose: np.ndarray, mids: np.ndarray, means: np.ndarray) -> np.ndarray:
    """The true cycle-mean position at every sample (m): the primitives' means joined linearly, held at the
    ends; the raw position where no primitive has run whole."""
    if len(mids) == 0:
        return pose[:, :2].copy()
    return np.c_[np.interp(t, mids, means[:, 0]), np.interp(t, mids, means[:, 1])]


@dataclass(frozen=True)
class Truth:
    """What the true trajectory says about a run, computed once: the error of every sample and of its cycle
    mean (m), the active segments, and the primitives run whole with their mid-times (s) and true means (m)."""

    error: np.ndarray
    segment: np.ndarray
    mean_error: np.ndarray
    whole: list[PrimitiveRecord]
    mids: np.ndarray
    means: np.ndarray


def measure_truth(path: Path, log: FollowLog, t: np.ndarray, pose: np.ndarray) -> Truth:
    """The run's :class:`Truth` from its recorded samples."""
    error, segment = true_errors(path, log, t, pose)
    whole, mids, means = primitive_means(log, t, pose)
    track = np.c_[cycle_mean_track(t, pose, mids, means), pose[:, 2]]
    return Truth(error, segment, true_errors(path, log, t, track)[0], whole, mids, means)


def audit_trigger(path: Path, log: FollowLog, truth: Truth, threshold_m: float) -> TriggerAudit:
    """At every evaluation, whether the truth said an event was due (the true cycle-mean |e| >= e_th and
    moving away, e and de/dt from the last two primitives' true means, e extrapolated to the evaluation)
    against whether one fired; evaluations within the audit margins of the trigger's edges are not judged."""
    mids, means = truth.mids, truth.means
    fired = {round(e["t_s"], 6) for e in log.events if e["kind"] == "deviation"}
    missed: list[float] = []
    spurious: list[float] = []
    judged = 0
    for ev in log.evaluations:
        before = np.flatnonzero(mids < ev["t_s"])[-2:]
        if len(before) < 2:
            continue
        e = path.cross_track(ev["segment"], means[before])
        rate = float((e[1] - e[0]) / (mids[before[1]] - mids[before[0]]))
        error = float(e[1] + rate * (ev["t_s"] - mids[before[1]]))
        if abs(abs(error) - threshold_m) < AUDIT_MARGIN_M or abs(rate) < AUDIT_MARGIN_M_S:
            continue
        judged += 1
        due = abs(error) >= threshold_m and error * rate > 0
        happened = round(ev["t_s"], 6) in fired
        if due and not happened:
            missed.append(ev["t_s"])
        elif happened and not due:
            spurious.append(ev["t_s"])
    return {"judged": judged, "missed_t_s": missed, "spurious_t_s": spurious}


def window_drift_m(path: Path, truth: Truth, window_s: float) -> float:
    """How far the true cycle mean strays in one evaluation window at the fastest the run's translations
    moved across their segment: the largest |de/dt| between consecutive translations' means, times the
    window (m)."""
    whole, mids, means = truth.whole, truth.mids, truth.means
    rates = [
        abs(float(np.diff(path.cross_track(a["segment"], means[k : k + 2]))[0]) / (mids[k + 1] - mids[k]))
        for k, (a, b) in enumerate(zip(whole, whole[1:]))
        if a["name"] == b["name"] == "translate" and a["segment"] == b["segment"]
    ]
    return max(rates, default=0.0) * window_s


class TriggerAudit(TypedDict):
    """Evaluations judged against the truth, and the times (s) of the events missed and fired for nothing."""

    judged: int
    missed_t_s: list[float]
    spurious_t_s: list[float]


class Score(TypedDict):
    """A run's figures on the true trajectory (m, m², s, fractions of the time after the first alignment);
    every one None when the run stopped before the path."""

    mse_m2: float | None
    mse_cycle_mean_m2: float | None
    rms_cycle_mean_error_m: float | None
    max_abs_error_m: float | None
    max_abs_cycle_mean_error_m: float | None
    in_band_fraction: float | None
    window_drift_m: float | None
    in_band_and_drift_fraction: float | None
    events_by_kind: dict[str, int] | None
    trigger_audit: TriggerAudit | None
    time_to_end_s: float | None


STEER_ALIGNMENT_S = 10.0  # steering's first alignment: the time a start facing off the path takes to turn onto it
SCORE_KEYS = tuple(Score.__annotations__)  # the figures' names, in the summary's order
NO_SCORE: Score = {
    "mse_m2": None,
    "mse_cycle_mean_m2": None,
    "rms_cycle_mean_error_m": None,
    "max_abs_error_m": None,
    "max_abs_cycle_mean_error_m": None,
    "in_band_fraction": None,
    "window_drift_m": None,
    "in_band_and_drift_fraction": None,
    "events_by_kind": None,
    "trigger_audit": None,
    "time_to_end_s": None,
}


def alignment_end_s(log: FollowLog, t: np.ndarray, steering: bool) -> float:
    """When the first alignment ends: the first translation's start; steering, which has no alignment of its
    own (it turns while it swims), STEER_ALIGNMENT_S after the start."""
    if steering:
        return float(t[0]) + STEER_ALIGNMENT_S
    return next((p["t_start_s"] for p in log.primitives if p["name"] == "translate"), float(t[-1]))


def score(
    path: Path, log: FollowLog, t: np.ndarray, truth: Truth, threshold_m: float, window_s: float, first: float
) -> Score:
    """The run's figures on the truth (samples at ``t``); time in the band, the cycle mean's RMS and largest
    error count from ``first``, the end of the first alignment (:func:`alignment_end_s`)."""
    error, mean_error = truth.error, truth.mean_error
    drift = window_drift_m(path, truth, window_s)
    after = t >= first - 1e-9
    events = [e["kind"] for e in log.events]
    return {
        "mse_m2": float(np.mean(error**2)),
        "mse_cycle_mean_m2": float(np.mean(mean_error**2)),
        "rms_cycle_mean_error_m": float(np.sqrt(np.mean(mean_error[after] ** 2))) if after.any() else 0.0,
        "max_abs_error_m": float(np.max(np.abs(error))),
        "max_abs_cycle_mean_error_m": float(np.max(np.abs(mean_error[after]))) if after.any() else 0.0,
        "in_band_fraction": float(np.mean(np.abs(mean_error[after]) < threshold_m)) if after.any() else 0.0,
        "window_drift_m": drift,
        "in_band_and_drift_fraction": (
            float(np.mean(np.abs(mean_error[after]) < threshold_m + drift)) if after.any() else 0.0
        ),
        "events_by_kind": {kind: events.count(kind) for kind in EVENT_KINDS},
        "trigger_audit": audit_trigger(path, log, truth, threshold_m),
        "time_to_end_s": float(log.primitives[-1]["t_end_s"]) if log.reached_end else None,
    }
