"""Fit free parameters to measured experiments: scipy's least_squares on residuals in units of their
uncertainties, the model evaluations of each round (a point, or a Jacobian's points) in parallel, then
uncertainties, correlations and identifiability from the Jacobian at the fit."""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares, minimize_scalar
from scipy.stats import qmc
from tqdm import tqdm

from purcell_twin.calibration_spec import Experiment, TargetsSpec
from purcell_twin.compare import ReplayedJoints
from purcell_twin.follow_run import run_follow
from purcell_twin.pool import WorkerPool
from purcell_twin.runs import run_gait, swimmer_length
from purcell_twin.sweep import metrics
from twin import config, stop
from twin.analytic import AnalyticModel
from twin.errors import ConfigError, SimulationDiverged, stop_status
from twin.sensors import joint_zeros
from twin.trajectory import Trajectory, gait_summary

PENALTY_SIGMA = 1e3  # the residual (in units of its uncertainty) of every target of a failed evaluation
# of the column-normalised Jacobian: below it a direction is not identified. Differences of runs integrated to
# sim.rtol 1e-6 over a step of 1e-3 of the range carry ~1e-3 of noise, and an exact product pair measures
# 5e-3; 1e-2 flags pairs correlated beyond 0.99995, whose uncertainties the targets amplify a hundredfold
WEAK_SINGULAR_VALUE = 1e-2
WEAK_COMPONENT = 0.3  # a parameter takes part in a weak direction with at least this share of it


def replay_encoders(params, t: np.ndarray, encoders: np.ndarray) -> tuple[dict, Trajectory]:
    """The analytic model with its joints following the encoders' angles (plus the joints' zero offsets: the
    encoders read the true angle less its offset) over the whole series, as one 'cycle' of its length."""
    span = float(t[-1] - t[0])
    joints = ReplayedJoints(t - t[0], encoders + joint_zeros(params), span)
    traj = AnalyticModel(params).simulate(joints, 1, keep_partial=True)
    summary = {"status": traj.extra.get("status", "completed"), **gait_summary(traj, swimmer_length(params))}
    return summary, traj


def evaluate(command: str, preset: str, dotted: dict, want_series: bool, encoders: tuple | None = None) -> dict:
    """One model evaluation (in a worker): its status, error, scalar metrics and, on request, the pose series;
    ``encoders`` = (t, angles) drive the joints instead of the gait. A diverged or failed run is a result with
    its error, not an exception."""
    start = time.perf_counter()
    result: dict = {"status": "completed", "error": None}
    try:
        params = config.load(preset, dotted=dotted)
        if command == "gait":
            summary, traj = run_gait(params) if encoders is None else replay_encoders(params, *encoders)
            if want_series:
                result.update(t=traj.t, pose=traj.pose)
        else:
            summary, _ = run_follow(params)
        result["metrics"] = metrics(summary)
        if summary["status"].startswith("diverged"):
            result.update(status="diverged", error=summary["status"])
    except SimulationDiverged as exc:
        result.update(status="diverged", error=str(exc))
    except ConfigError as exc:
        result.update(status="failed", error=str(exc))
    result["wall_time_s"] = time.perf_counter() - start
    return result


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
    """The experiment's residuals in units of their uncertainties; PENALTY_SIGMA each if the run failed."""
    n = len(experiment.residual_names())
    if result["status"] != "completed":
        return np.full(n, PENALTY_SIGMA)
    values = model_values(experiment, result)
    r = [(v - t.value) / t.sigma for v, t in zip(values, experiment.targets)]
    if experiment.series is not None:
        r += series_residuals(experiment, result).tolist()
    return np.array(r, dtype=float)


@dataclass
class Evaluator:
    """Model evaluations of the experiments at points of the unit box (u in [0, 1] per free parameter), on a
    process pool (or in this process for one worker); every failure is kept for the report."""

    spec: TargetsSpec
    pool: WorkerPool | None
    bar: tqdm
    evaluations: int = 0
    failures: list = field(default_factory=list)

    def values(self, u: np.ndarray) -> np.ndarray:
        """The free parameters' values (their units) at u."""
        low = np.array([f.low for f in self.spec.free])
        high = np.array([f.high for f in self.spec.free])
        return low + np.clip(u, 0.0, 1.0) * (high - low)

    def run(self, points: list[np.ndarray], experiments: tuple[Experiment, ...]) -> list[dict]:
        """Per point, experiment name -> result."""
        jobs = {
            (i, e.name): (
                evaluate,
                e.command,
                self.spec.preset,
                self.spec.dotted(e, self.values(u)),
                e.series is not None,
                None if e.series is None or e.series.encoders is None else (e.series.t, e.series.encoders),
            )
            for i, u in enumerate(points)
            for e in experiments
        }
        if self.pool is None:
            results = {}
            for key, (fn, *args) in jobs.items():
                results[key] = fn(*args)
                stop.check()  # a run stopped by Ctrl-C returns; the stop goes on from here
                self.bar.update()
        else:
            results = self.pool.run(jobs, on_result=lambda key, result: self.bar.update(), progress=False)
        self.evaluations += len(jobs)
        for (i, name), result in results.items():
            if result["status"] != "completed":
                at = dict(zip((f.path for f in self.spec.free), self.values(points[i]).tolist()))
                self.failures.append(
                    {"experiment": name, "at": at, "status": result["status"], "error": result["error"]}
                )
        return [{e.name: results[(i, e.name)] for e in experiments} for i in range(len(points))]


def stacked(experiments: tuple[Experiment, ...], results: dict) -> np.ndarray:
    return np.concatenate([residuals(e, results[e.name]) for e in experiments])


@dataclass
class Problem:
    """The least-squares problem on the unit box. The last point's results are remembered (the optimiser asks
    for the Jacobian at the point it has just evaluated), and so is the best point seen (reported on Ctrl-C)."""

    evaluator: Evaluator
    last: tuple = ((), {}, np.zeros(0))  # key, results by experiment, residuals
    best: tuple = (np.inf, None)

    def results(self, u: np.ndarray) -> tuple[dict, np.ndarray]:
        """The fitted-on experiments' results at u and their stacked residuals."""
        key = tuple(np.round(u, 15))
        if key != self.last[0]:
            results = self.evaluator.run([u], self.evaluator.spec.fitted_on)[0]
            self.last = (key, results, stacked(self.evaluator.spec.fitted_on, results))
        r = self.last[2]
        cost = 0.5 * float(r @ r)
        if cost < self.best[0]:
            self.best = (cost, u.copy())
            self.evaluator.bar.set_postfix(cost=f"{cost:.4g}", refresh=False)
        return self.last[1], r

    def fun(self, u: np.ndarray) -> np.ndarray:
        return self.results(u)[1]

    def jac(self, u: np.ndarray) -> np.ndarray:
        """Forward differences of diff_step (of each range; backward at the upper bound), all at once: the
        optimiser's Jacobian."""
        r0 = self.fun(u)
        h = self.evaluator.spec.diff_step
        steps = [h if u[k] + h <= 1.0 else -h for k in range(len(u))]
        rounds = self.evaluator.run([u + np.eye(len(u))[k] * steps[k] for k in range(len(u))], self.fitted_on)
        columns = [(stacked(self.fitted_on, res) - r0) / step for res, step in zip(rounds, steps)]
        return np.stack(columns, axis=1)

    def central_jac(self, u: np.ndarray) -> np.ndarray:
        """Central differences (one-sided at a bound) at the fit, for the uncertainties and identifiability:
        their error is second order in the step, so that a pair entering only as a product shows as
        singular (a forward difference leaves a first-order difference between its columns)."""
        h = self.evaluator.spec.diff_step
        lower = [max(u[k] - h, 0.0) for k in range(len(u))]
        upper = [min(u[k] + h, 1.0) for k in range(len(u))]
        unit = np.eye(len(u))
        points = [u + unit[k] * (lower[k] - u[k]) for k in range(len(u))]
        points += [u + unit[k] * (upper[k] - u[k]) for k in range(len(u))]
        rounds = [stacked(self.fitted_on, res) for res in self.evaluator.run(points, self.fitted_on)]
        n = len(u)
        return np.stack([(rounds[n + k] - rounds[k]) / (upper[k] - lower[k]) for k in range(n)], axis=1)

    @property
    def fitted_on(self) -> tuple[Experiment, ...]:
        return self.evaluator.spec.fitted_on


def identifiability(jac_u: np.ndarray, names: list[str]) -> dict:
    """Singular values of the Jacobian with unit columns, and the parameters in its weak directions: those the
    targets do not depend on, or that enter them only in a combination with others."""
    norms = np.linalg.norm(jac_u, axis=0)
    unused = [n for n, c in zip(names, norms) if c == 0.0]
    scaled = jac_u / np.where(norms > 0, norms, 1.0)
    _, s, vt = np.linalg.svd(scaled, full_matrices=True)
    s_full = np.concatenate([s, np.zeros(len(names) - len(s))])
    weak = []
    for k, value in enumerate(s_full):
        if value < WEAK_SINGULAR_VALUE * max(s_full.max(), 1e-300):
            involved = [n for n, c in zip(names, vt[k]) if abs(c) >= WEAK_COMPONENT and n not in unused]
            if involved:
                weak.append({"singular_value": float(value), "parameters": involved})
    return {
        "singular_values": s_full.tolist(),
        "unused": unused,
        "weak_combinations": weak,
        "unidentified": sorted(set(unused) | {n for w in weak for n in w["parameters"]}),
    }


def uncertainties(jac_x: np.ndarray, r: np.ndarray, unidentified: set, names: list[str]) -> dict:
    """Covariance (J^T J)^-1 scaled by the reduced chi-square of the residual (when there are more residuals
    than parameters), standard deviations and correlations; an unidentified parameter's are infinite."""
    m, n = jac_x.shape
    dof = m - n
    chi2_per_dof = float(r @ r) / dof if dof > 0 else None
    covariance = np.linalg.pinv(jac_x.T @ jac_x) * (chi2_per_dof if chi2_per_dof else 1.0)
    sd = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    with np.errstate(divide="ignore", invalid="ignore"):
        correlation = covariance / np.outer(sd, sd)
    bad = [k for k, name in enumerate(names) if name in unidentified]
    sd[bad] = np.inf
    correlation[bad, :] = np.nan
    correlation[:, bad] = np.nan
    return {"sd": sd, "correlation": correlation, "chi2_per_dof": chi2_per_dof, "dof": dof}


def experiment_rows(spec: TargetsSpec, before: dict, after: dict) -> list[dict]:
    """Every experiment's targets before and after the fit, with residuals in units of their uncertainties."""
    rows = []
    unknown = {"status": "not run", "error": None}
    for e in spec.experiments:
        b, a = before[e.name], (after or {}).get(e.name, unknown)
        targets = []
        for t, vb, va in zip(e.targets, model_values(e, b), model_values(e, a)):
            targets.append(
                {
                    "metric": t.metric,
                    "measured": t.value,
                    "sigma": t.sigma,
                    "magnitude": t.magnitude,
                    "before": vb,
                    "after": va,
                    "residual_before": None if vb is None else (vb - t.value) / t.sigma,
                    "residual_after": None if va is None else (va - t.value) / t.sigma,
                }
            )
        row = {
            "name": e.name,
            "command": e.command,
            "held_out": e.held_out,
            "status_before": b["status"],
            "status_after": a["status"],
            "error_after": a["error"],
            "targets": targets,
        }
        if e.series is not None:
            rms = {
                k: float(np.sqrt(np.mean(series_residuals(e, res) ** 2))) if res["status"] == "completed" else None
                for k, res in (("before", b), ("after", a))
            }
            row["series"] = {
                "file": e.series.file,
                "samples": len(e.series.t),
                "rms_residual_before": rms["before"],
                "rms_residual_after": rms["after"],
            }
        rows.append(row)
    return rows


def calibrate(spec: TargetsSpec, workers: int) -> dict:
    """Fit the free parameters from the given start and ``starts - 1`` more (a seeded Latin hypercube over
    the bounds), keeping the best fit; the summary. Its status is ``completed``, ``stopped`` (the
    optimiser's limit), or ``interrupted`` / ``terminated`` (Ctrl-C, SIGTERM: the best point reached is
    reported, without uncertainties)."""
    started = time.perf_counter()
    low = np.array([f.low for f in spec.free])
    span = np.array([f.high for f in spec.free]) - low
    u0 = (np.array([f.start for f in spec.free]) - low) / span
    after, jac_u = None, None
    workers = min(workers, 2 * len(spec.free) * len(spec.experiments))  # the most runs a round holds
    pool = WorkerPool(workers) if workers > 1 else contextlib.nullcontext()
    with tqdm(desc="calibrate", unit="run", delay=2.0, leave=False, disable=None) as bar, pool:
        evaluator = Evaluator(spec, pool if workers > 1 else None, bar)
        problem = Problem(evaluator)
        before = evaluator.run([u0], spec.experiments)[0]
        starts = [u0, *qmc.LatinHypercube(d=len(u0), seed=spec.seed).random(spec.starts - 1)]
        fits: list[dict] = []
        try:
            best = None
            for start in starts:
                fit = least_squares(
                    problem.fun,
                    start,
                    jac=problem.jac,
                    bounds=(0.0, 1.0),
                    loss=spec.loss,
                    f_scale=spec.f_scale,
                    max_nfev=spec.max_evaluations,
                    x_scale=1.0,
                )
                fits.append(
                    {
                        "start": evaluator.values(start).tolist(),
                        "fitted": evaluator.values(fit.x).tolist(),
                        "cost": _cost(fit.fun),
                        "message": fit.message,
                    }
                )
                if best is None or _cost(fit.fun) < _cost(best.fun):
                    best = fit
            solution, status, message = best.x, "completed" if best.success else "stopped", best.message
            jac_u = problem.central_jac(solution)
            after = {**problem.results(solution)[0], **evaluator.run([solution], spec.held_out)[0]}
        except KeyboardInterrupt as exc:
            status, message = stop_status(exc), "stopped before the fit converged; the best point reached"
            solution = problem.best[1] if problem.best[1] is not None else u0
    summary = {
        "status": status,
        "message": message,
        "targets_file": spec.file,
        "preset": spec.preset,
        "plant": spec.plant,
        "loss": spec.loss,
        "workers": workers,
        "evaluations": evaluator.evaluations,
        "wall_time_s": time.perf_counter() - started,
        "residuals_fitted_on": int(sum(len(e.residual_names()) for e in spec.fitted_on)),
        "cost_start": _cost(stacked(spec.fitted_on, before)),
        "cost_fitted": problem.best[0] if after is None else _cost(problem.fun(solution)),
        "starts": fits,
    }
    summary.update(
        describe_fit(spec, evaluator.values(solution), jac_u, problem.fun(solution) if after else None, span)
    )
    summary["experiments"] = experiment_rows(spec, before, after)
    summary["failed_evaluations"] = evaluator.failures
    return summary


def _cost(r: np.ndarray) -> float:
    return 0.5 * float(r @ r)


def describe_fit(spec: TargetsSpec, fitted: np.ndarray, jac_u: np.ndarray | None, r, span: np.ndarray) -> dict:
    """The fitted values with their uncertainties, correlations and identifiability (none without a Jacobian)."""
    names = [f.path for f in spec.free]
    ident = identifiability(jac_u, names) if jac_u is not None else None
    unc = uncertainties(jac_u / span, r, set(ident["unidentified"]), names) if ident is not None else None
    free = []
    for k, (f, v) in enumerate(zip(spec.free, fitted)):
        edge = 1e-6 * (f.high - f.low)
        free.append(
            {
                "path": f.path,
                "unit": f.unit,
                "low": f.low,
                "high": f.high,
                "start": f.start,
                "fitted": float(v),
                "sd": None if unc is None else float(unc["sd"][k]),
                "at_bound": bool(v - f.low <= edge or f.high - v <= edge),
            }
        )
    out: dict = {"free": free, "fitted_overrides": {f.path: float(v) for f, v in zip(spec.free, fitted)}}
    out["identifiability"] = ident
    if unc is not None:
        out["correlation"] = [[None if np.isnan(c) else float(c) for c in row] for row in unc["correlation"]]
        out["chi2_per_dof"], out["dof"] = unc["chi2_per_dof"], unc["dof"]
    return out
