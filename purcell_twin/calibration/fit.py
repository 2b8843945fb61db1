"""Fit free parameters to measured experiments: scipy's least_squares on the residuals of
``calibration_residuals``, the model evaluations of each round (a point, or a Jacobian's points) in parallel,
then uncertainties, correlations and identifiability from the Jacobian at the fit."""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import qmc
from tqdm import tqdm

from purcell_twin.calibration.residuals import evaluate, model_values, series_residuals, stacked
from purcell_twin.calibration.spec import Experiment, TargetsSpec
from purcell_twin.runs.pool import WorkerPool
from twin.errors import stop_status
from twin.stop import StopToken

# of the column-normalised Jacobian: below it a direction is not identified. Runs integrated to the default
# sim.rtol, 1e-8 (twin/params.py), vary smoothly with the parameters (to ~3e-9 of the displacement per cycle), so
# differences over a step of 1e-3 of the range carry ~1e-5 of noise or less, and an exact product pair (float.C_D
# and float.draft_m without the float's added mass, tests/test_calibration.py) measures ~4e-5 of the largest
# singular value; 1e-2 flags pairs correlated beyond 0.9998 (two unit columns with correlation c have singular values
# sqrt(1 +- c)), whose uncertainties the targets amplify a hundredfold
WEAK_SINGULAR_VALUE = 1e-2
WEAK_COMPONENT = 0.3  # a parameter takes part in a weak direction with at least this share of it
# of a parameter's range: a fitted value this close to a bound is at it. The trust-region fit approaches an active
# bound without landing on it: paper-sim's geometry.link_height_m ended 2e-6 m (2e-5 of its range) below 0.10 m
AT_BOUND = 1e-4


@dataclass
class Evaluator:
    """Model evaluations of the experiments at points of the unit box (u in [0, 1] per free parameter), on a
    process pool (or in this process for one worker); every failure is kept for the report."""

    spec: TargetsSpec
    pool: WorkerPool | None
    bar: tqdm
    stop: StopToken = field(default_factory=StopToken)
    evaluations: int = 0
    failures: list = field(default_factory=list)

    def values(self, u: np.ndarray) -> np.ndarray:
        """The free parameters' values (their units) at u."""
        low, high = self.spec.bounds
        return low + np.clip(u, 0.0, 1.0) * (high - low)

    def run(self, points: list[np.ndarray], experiments: tuple[Experiment, ...]) -> list[dict]:
        """Per point, experiment name -> result."""
        jobs: dict[tuple[int, str], tuple] = {
            (i, e.name): (
                evaluate,
                e.command,
                self.spec.preset,
                self.spec.dotted(e, self.values(u)),
                e.series is not None,
                None if e.series is None or e.series.encoders is None else (e.series.t, e.series.encoders),
                e.steady,
            )
            for i, u in enumerate(points)
            for e in experiments
        }
        if self.pool is None:
            results = {}
            for key, (fn, *args) in jobs.items():
                results[key] = fn(*args)
                self.stop.check()  # a run stopped by Ctrl-C returns; the stop goes on from here
                self.bar.update()
        else:
            results = self.pool.run(
                jobs, on_result=lambda key, result: self.bar.update(), progress=False, stop=self.stop
            )
        self.evaluations += len(jobs)
        for (i, name), result in results.items():
            if result["status"] != "completed":
                at = dict(zip((f.path for f in self.spec.free), self.values(points[i]).tolist()))
                self.failures.append(
                    {"experiment": name, "at": at, "status": result["status"], "error": result["error"]}
                )
        return [{e.name: results[(i, e.name)] for e in experiments} for i in range(len(points))]


@dataclass
class Problem:
    """The least-squares problem on the unit box. The last point's results are remembered (the optimiser asks
    for the Jacobian at the point it has just evaluated), and so is the best point seen (reported on Ctrl-C)."""

    evaluator: Evaluator
    last: tuple = ((), {}, np.zeros(0))  # key, results by experiment, residuals
    best: tuple = (np.inf, None)

    def remember(self, u: np.ndarray, results: dict) -> None:
        """Results at u, evaluated here or elsewhere (the start, with every experiment, for the optimiser's first
        call): the last point, and the best if it is (so that a stop at once still reports the start's cost)."""
        r = stacked(self.fitted_on, results)
        self.last = (tuple(np.round(u, 15)), results, r)
        cost = 0.5 * float(r @ r)
        if cost < self.best[0]:
            self.best = (cost, u.copy())
            self.evaluator.bar.set_postfix(cost=f"{cost:.4g}", refresh=False)

    def results(self, u: np.ndarray) -> tuple[dict, np.ndarray]:
        """The fitted-on experiments' results at u and their stacked residuals."""
        if tuple(np.round(u, 15)) != self.last[0]:
            self.remember(u, self.evaluator.run([u], self.fitted_on)[0])
        return self.last[1], self.last[2]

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
    weak: list[dict] = []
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


def sd_entry(name: str, sd: float | None, ident: dict | None) -> dict:
    """A free parameter's standard deviation as calibration.json holds it (strict JSON: no Infinity): a number,
    or null with the reason beside it, ``sd_reason``: the fit was stopped (no ``sd``), or the parameter is
    unidentified (an infinite ``sd``; ``ident`` says why)."""
    if sd is None or ident is None:
        return {"sd": None, "sd_reason": "no uncertainty: the fit was stopped"}
    if math.isfinite(sd):
        return {"sd": sd, "sd_reason": None}
    if name in ident["unused"]:
        return {"sd": None, "sd_reason": "unidentified: the targets do not depend on it"}
    partners = sorted({n for w in ident["weak_combinations"] if name in w["parameters"] for n in w["parameters"]})
    others = ", ".join(n for n in partners if n != name) or "others"
    return {"sd": None, "sd_reason": f"unidentified: it enters the targets only in a combination with {others}"}


def experiment_rows(spec: TargetsSpec, before: dict, after: dict | None) -> list[dict]:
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
                    "residual_before": None if vb is None else t.residual(vb),
                    "residual_after": None if va is None else t.residual(va),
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


def calibrate(spec: TargetsSpec, workers: int, stop: StopToken | None = None) -> dict:
    """Fit the free parameters from the given start and ``starts - 1`` more (a seeded Latin hypercube over
    the bounds), keeping the best fit; the summary. Its status is ``completed``, ``stopped`` (the
    optimiser's limit), or ``interrupted`` / ``terminated`` (Ctrl-C, SIGTERM: the best point reached is
    reported, without uncertainties)."""
    started = time.perf_counter()
    low, high = spec.bounds
    span = high - low
    u0 = (np.array([f.start for f in spec.free]) - low) / span
    after, jac_u = None, None
    workers = min(workers, 2 * len(spec.free) * len(spec.experiments))  # the most runs a round holds
    pool = WorkerPool(workers) if workers > 1 else None
    with (
        tqdm(desc="calibrate", unit="run", delay=2.0, leave=False, disable=None) as bar,
        pool or contextlib.nullcontext(),
    ):
        evaluator = Evaluator(spec, pool, bar, stop or StopToken())
        problem = Problem(evaluator)
        before = evaluator.run([u0], spec.experiments)[0]
        problem.remember(u0, before)  # the first fit starts here: not run again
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
            assert best is not None  # there is at least one start
            solution, status, message = best.x, "completed" if best.success else "stopped", best.message
            jac_u = problem.central_jac(solution)
            after = {**problem.results(solution)[0], **evaluator.run([solution], spec.held_out)[0]}
        except KeyboardInterrupt as exc:
            status, message = stop_status(exc), "stopped before the fit converged; the best point reached"
            solution = problem.best[1]
    r_fit = None if after is None else problem.fun(solution)  # remembered: no run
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
        "residuals_fitted_on": sum(e.residual_count for e in spec.fitted_on),
        "cost_start": _cost(stacked(spec.fitted_on, before)),
        "cost_fitted": problem.best[0] if r_fit is None else _cost(r_fit),
        "starts": fits,
    }
    summary.update(describe_fit(spec, evaluator.values(solution), jac_u, r_fit, span))
    summary["experiments"] = experiment_rows(spec, before, after)
    summary["failed_evaluations"] = evaluator.failures
    return summary


def _cost(r: np.ndarray) -> float:
    return 0.5 * float(r @ r)


def at_bound(value: float, low: float, high: float) -> bool:
    """Whether a fitted value ended at one of its bounds: within ``AT_BOUND`` of the range from it."""
    edge = AT_BOUND * (high - low)
    return value - low <= edge or high - value <= edge


def describe_fit(spec: TargetsSpec, fitted: np.ndarray, jac_u: np.ndarray | None, r, span: np.ndarray) -> dict:
    """The fitted values with their uncertainties, correlations and identifiability (none without a Jacobian)."""
    names = [f.path for f in spec.free]
    ident = identifiability(jac_u, names) if jac_u is not None else None
    unc = uncertainties(jac_u / span, r, set(ident["unidentified"]), names) if ident is not None else None
    free = []
    for k, (f, v) in enumerate(zip(spec.free, fitted)):
        free.append(
            {
                "path": f.path,
                "unit": f.unit,
                "low": f.low,
                "high": f.high,
                "start": f.start,
                "fitted": float(v),
                **sd_entry(f.path, None if unc is None else float(unc["sd"][k]), ident),
                "at_bound": at_bound(float(v), f.low, f.high),
            }
        )
    out: dict = {"free": free, "fitted_overrides": {f.path: float(v) for f, v in zip(spec.free, fitted)}}
    out["identifiability"] = ident
    if unc is not None:
        out["correlation"] = [[None if np.isnan(c) else float(c) for c in row] for row in unc["correlation"]]
        out["chi2_per_dof"], out["dof"] = unc["chi2_per_dof"], unc["dof"]
    return out
