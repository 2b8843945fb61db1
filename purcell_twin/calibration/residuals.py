"""One model evaluation of an experiment, in a worker, and its residuals: each measured metric's, and a pose
series' after placing the model in the measurement's frame, in units of their uncertainties."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from purcell_twin.calibration.spec import Experiment
from purcell_twin.runs import commands
from purcell_twin.runs.commands import metrics
from purcell_twin.runs.gait_runs import energy_reason, swimmer_length, total_mass
from purcell_twin.settings import config
from twin.analytic import AnalyticModel
from twin.joint_motion import ReplayedJoints
from twin.sensors import joint_zeros
from twin.trajectory import Trajectory, gait_summary

PENALTY_SIGMA = 1e3  # the residual (in units of its uncertainty) of every target of a failed evaluation


def replay_encoders(params, t: np.ndarray, encoders: np.ndarray) -> tuple[dict, Trajectory]:
    """The analytic model with its joints following the encoders' angles (plus the joints' zero offsets: the
    encoders read the true angle less its offset) over the whole series, as one 'cycle' of its length."""
    span = float(t[-1] - t[0])
    joints = ReplayedJoints(t - t[0], encoders + joint_zeros(params), span)
    traj = AnalyticModel(params).simulate(joints, 1, keep_partial=True)
    metrics = gait_summary(traj, swimmer_length(params), total_mass(params), energy_reason("analytic"))
    summary = {"status": traj.extra.get("status", "completed"), **metrics}
    return summary, traj


def evaluate(
    command: str, preset: str, dotted: dict, want_series: bool, encoders: tuple | None = None, steady: bool = False
) -> dict:
    """One model evaluation (in a worker): its status, error, scalar metrics and, on request, the pose series;
    ``encoders`` = (t, angles) drive the joints instead of the gait. A diverged or failed run is a result with
    its error, not an exception; so is a run that never became steady where ``steady`` metrics are wanted
    (status ``unsteady``, the summary's ``steady_reason`` as its error)."""

    def run() -> dict:
        params = config.load(preset, dotted=dotted)
        if encoders is not None:
            summary, traj = replay_encoders(params, *encoders)
        else:
            summary, traj = commands.run(command, params)
        result: dict = {"metrics": metrics(summary)}
        if want_series:
            result.update(t=traj.t, pose=traj.pose)
        if summary["status"].startswith("diverged"):
            result.update(status="diverged", error=summary["status"])
        elif steady and summary["steady"] is None:
            result.update(status="unsteady", error=summary["steady_reason"])
        return result

    return commands.guarded(run)


def model_values(experiment: Experiment, result: dict) -> list[float | None]:
    """The model's value of each measured metric (its magnitude where the target says so); None if the run
    failed or was not run."""
    if result["status"] != "completed":
        return [None] * len(experiment.targets)
    values = [float(result["metrics"][t.metric]) for t in experiment.targets]
    return [abs(v) if t.magnitude else v for v, t in zip(values, experiment.targets)]


def aligned(model: np.ndarray, measured: np.ndarray, sigma_m: float, sigma_rad: float) -> np.ndarray:
    """The model's poses (N, 3) moved by the rigid planar motion that best fits them to the measured ones,
    positions and headings weighted by their uncertainties: the measurement's frame is not the model's.
    The translation is the centroids' offset; the rotation phi minimises the weighted sum, -(a cos phi +
    b sin phi) / sigma_m^2 + sum (theta + phi - theta_measured)^2 / (2 sigma_rad^2), found by scipy."""
    p, q = model[:, :2], measured[:, :2]
    dp, dq = p - p.mean(axis=0), q - q.mean(axis=0)
    h = dp.T @ dq
    a, b = h[0, 0] + h[1, 1], h[0, 1] - h[1, 0]
    dtheta = measured[:, 2] - model[:, 2]
    phi0 = float(np.arctan2(b, a))

    def objective(phi: float) -> float:
        return -(a * np.cos(phi) + b * np.sin(phi)) / sigma_m**2 + np.sum((phi - dtheta) ** 2) / (2 * sigma_rad**2)

    phi = minimize_scalar(objective, bracket=(phi0 - 0.1, phi0 + 0.1)).x
    c, s = np.cos(phi), np.sin(phi)
    xy = dp @ np.array([[c, s], [-s, c]]) + q.mean(axis=0)
    return np.column_stack([xy, model[:, 2] + phi])


def series_residuals(experiment: Experiment, result: dict) -> np.ndarray:
    """(model - measured) / sigma of every sample and coordinate: the model sampled at the series' times from
    its start, then placed by the rigid motion that best fits the measured positions."""
    series = experiment.series
    assert series is not None
    measured = series.pose.copy()
    measured[:, 2] = np.unwrap(measured[:, 2])
    t = series.t - series.t[0]
    model = np.stack([np.interp(t, result["t"] - result["t"][0], result["pose"][:, k]) for k in range(3)], axis=1)
    model[:, 2] += 2 * np.pi * np.round((measured[0, 2] - model[0, 2]) / (2 * np.pi))  # the same turn count
    placed = aligned(model, measured, series.sigma_m, series.sigma_rad)
    sigma = np.array([series.sigma_m, series.sigma_m, series.sigma_rad])
    return ((placed - measured) / sigma).ravel()


def residuals(experiment: Experiment, result: dict) -> np.ndarray:
    """The experiment's residuals in units of their uncertainties; PENALTY_SIGMA each if the run failed (or,
    measured on the steady cycles, never became steady)."""
    if result["status"] != "completed":
        return np.full(experiment.residual_count, PENALTY_SIGMA)
    values = model_values(experiment, result)  # every one a number: the run completed
    r = [t.residual(v) for v, t in zip(values, experiment.targets) if v is not None]
    if experiment.series is not None:
        r += series_residuals(experiment, result).tolist()
    return np.array(r, dtype=float)


def stacked(experiments: tuple[Experiment, ...], results: dict) -> np.ndarray:
    return np.concatenate([residuals(e, results[e.name]) for e in experiments])
