"""The follower's belief: the swimmer's cycle-mean pose (the centre of its wobble) after each primitive, from
the motion-capture samples received so far (stamped with their capture time) and the primitives' profiles;
primitives not observed yet are predicted from the last observed one (and the drift the follower measured)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.measurement import PoseMeasurements
from controllers.primitives import Primitive
from twin.se2 import compose

MIN_SAMPLES = 3  # fewer samples of a primitive than this and its cycle mean is predicted, not measured


def cycle_mean_from_samples(
    t_capture: np.ndarray, poses: np.ndarray, t_start: float, primitive: Primitive, yaw_guess: float
) -> np.ndarray:
    """The cycle-mean pose of a primitive started at ``t_start`` from samples captured during it: each sample
    is the cycle-mean pose composed with the primitive's wobble at its phase; yaw by circular mean (kept
    within half a turn of ``yaw_guess``), then position by mean."""
    wobble = primitive.wobble(t_capture - t_start)
    yaw = float(np.angle(np.mean(np.exp(1j * (poses[:, 2] - wobble[:, 2])))))  # the circular mean
    yaw += 2 * np.pi * np.round((yaw_guess - yaw) / (2 * np.pi))
    c, s = np.cos(yaw), np.sin(yaw)
    offset = np.c_[c * wobble[:, 0] - s * wobble[:, 1], s * wobble[:, 0] + c * wobble[:, 1]]
    xy = np.mean(poses[:, :2] - offset, axis=0)
    return np.array([xy[0], xy[1], yaw])


@dataclass
class Executed:
    """A primitive the plant has run, and what the motion capture has said about it so far."""

    primitive: Primitive
    t_start_s: float
    t_end_s: float
    measured: np.ndarray | None = None  # cycle-mean pose from its own samples
    n_samples: int = 0
    final: bool = False  # every sample of it that will ever arrive has arrived

    @property
    def observed(self) -> bool:
        return self.n_samples >= MIN_SAMPLES


class CycleMeanEstimator:
    """Cycle-mean poses of the primitives run so far: measured where enough samples have arrived, predicted
    from the previous one where not (a delayed or lossy motion capture), by the primitives' half steps or, with
    ``exact_steps``, by the exact step between their cycle means."""

    def __init__(
        self, mocap: PoseMeasurements, translate: Primitive, start_pose, drift_pairs: int, exact_steps: bool = False
    ):
        """``drift_pairs``: how many consecutive observed pairs of primitives the drift is averaged over;
        ``exact_steps``: whether one cycle mean moves to the next by :meth:`Primitive.mean_step_to` (steering,
        which changes gait every cycle) or by two half steps (rotate, the paper's, kept so that its runs stay the
        same to the bit; the two agree in yaw, and in position to about 0.1 cm for rotate's translation repeated)."""
        self.mocap, self.drift_pairs, self.exact_steps = mocap, drift_pairs, exact_steps
        # before any motion: the centre of the wobble a translation started at the start pose would have
        self.start_mean = compose(np.asarray(start_pose, dtype=float), translate.mean_pose)
        self.history: list[Executed] = []
        self.means: list[np.ndarray] = []  # the current belief of every executed primitive's cycle mean
        self._settled = 0  # index of the last primitive measured for good (the chain is renewed from it)
        self.drift_mps = np.zeros(2)  # the water's drift (m/s), as last measured (none until a pair is observed)

    def add(self, primitive: Primitive, t_start_s: float, t_end_s: float) -> None:
        """A primitive has run from t_start_s to t_end_s (now): take in every sample that has arrived, then
        measure the drift anew."""
        self.history.append(Executed(primitive, t_start_s, t_end_s))
        self.mocap.poll(t_end_s)
        self._update(t_end_s)
        drift = self.measured_drift_mps(self.drift_pairs)
        if drift is not None:
            self.drift_mps = drift

    def _update(self, now_s: float) -> None:
        """Take in the samples arrived by ``now_s`` and renew the chain of beliefs from the last primitive
        whose samples have all arrived and were enough: its mean is measured for good, so the beliefs before
        it no longer feed anything and are kept."""
        complete_s = self.mocap.complete_until_s(now_s)
        means = self.means[: self._settled]
        settled = self._settled
        for k in range(self._settled, len(self.history)):
            run = self.history[k]
            predicted = self._predict(means[-1] if means else None, self.history[k - 1] if k else None, run)
            if not run.final:
                t, poses = self.mocap.received(now_s, since_s=run.t_start_s)
                during = t < run.t_end_s - 1e-9
                run.n_samples = int(np.count_nonzero(during))
                if run.observed:
                    run.measured = cycle_mean_from_samples(
                        t[during], poses[during], run.t_start_s, run.primitive, predicted[2]
                    )
                run.final = complete_s >= run.t_end_s - 1e-9
            means.append(run.measured if run.observed and run.measured is not None else predicted)
            if run.final and run.observed:
                settled = k
        self.means, self._settled = means, settled

    def _predict(self, previous_mean, previous: Executed | None, run: Executed) -> np.ndarray:
        """The cycle mean of ``run`` from the one before it: its still-water step (:meth:`_still`), and the water's
        drift over the time between their middles."""
        if previous is None or previous_mean is None:
            return self.start_mean.copy()
        mean = self._still(previous_mean, previous.primitive, run.primitive)
        mean[:2] += self.drift_mps * 0.5 * (run.t_end_s - previous.t_start_s)
        return mean

    def _still(self, mean: np.ndarray, previous: Primitive, run: Primitive) -> np.ndarray:
        """The cycle mean of ``run`` in still water, from ``mean``, that of the primitive ``previous`` before it."""
        if self.exact_steps:
            return compose(mean, previous.mean_step_to(run))
        return compose(compose(mean, previous.half_step), run.half_step)

    def measured_drift_mps(self, pairs: int) -> np.ndarray | None:
        """The water's drift (a current, and whatever else carries the swimmer off its characterised
        motion), m/s: how fast the measured cycle means moved off the still-water prediction from the one
        before (:meth:`_still`), averaged over the last ``pairs`` consecutive observed pairs; rotations,
        which hardly swim, measure it as well as translations. None until one pair is observed."""
        rates = []
        for k in range(len(self.history) - 1, 0, -1):
            before, run = self.history[k - 1], self.history[k]
            if not (before.observed and run.observed) or before.measured is None or run.measured is None:
                continue
            still = self._still(before.measured, before.primitive, run.primitive)
            rates.append((run.measured[:2] - still[:2]) / (0.5 * (run.t_end_s - before.t_start_s)))
            if len(rates) == pairs:
                break
        return np.mean(rates, axis=0) if rates else None

    def now(self) -> np.ndarray:
        """The centred cycle-mean pose at the end of the last primitive (x m, y m, yaw rad)."""
        if not self.history:
            return self.start_mean.copy()
        last = self.history[-1]
        centre = compose(self.means[-1], last.primitive.half_step)
        centre[:2] += self.drift_mps * 0.5 * (last.t_end_s - last.t_start_s)
        return centre

    def observed_since(self, t_s: float, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Mid-cycle times (s) and measured cycle-mean poses of the primitives named one of ``names`` started at
        or after ``t_s`` that the motion capture has observed."""
        runs = [
            (0.5 * (r.t_start_s + r.t_end_s), r.measured)
            for r in self.history
            if r.t_start_s >= t_s - 1e-9 and r.primitive.name in names and r.observed and r.measured is not None
        ]
        if not runs:
            return np.zeros(0), np.zeros((0, 3))
        times, poses = zip(*runs)
        return np.array(times), np.array(poses)
