"""An optimisation from its SPEC to its summary: the family's search, the best square's under the same limits
(the baseline), both re-run on the twin, and at a five times finer physics step; stopped by Ctrl-C or
SIGTERM, the best point reached is what it reports."""

from __future__ import annotations

import contextlib
import time
from typing import TypedDict

import numpy as np
from tqdm import tqdm

from controllers.shape_space import fourier_peak
from purcell_twin.optimise.families import family, start_rows
from purcell_twin.optimise.search import FIGURES, Search, evaluate_gait, objective_value
from purcell_twin.optimise.spec import OptimiseSpec
from purcell_twin.runs.pool import WorkerPool
from purcell_twin.settings import config
from twin.errors import stop_status
from twin.stop import StopToken

FINER_STEP = 5  # the physics step divided by this checks that no optimum wins by the integrator's error
STEP_TOLERANCE = 0.02  # the figures at the finer step agree within this (relative)
TWIN_TOLERANCE = 0.10  # an analytic search's optimum: the twin within this of the prediction
BASELINE_BUDGET_PER_COORDINATE = 150  # the baseline's (square's) search: evaluations per coordinate, at most the SPEC's


ROTATION_SCALE_RAD = 0.1  # a change of the turn per cycle is relative to |turn|, or to this where it is smaller


def relative_changes(reference: dict | None, other: dict | None) -> dict | None:
    """Per figure, (other - reference) / |reference| (None where either is missing or the reference is 0); the
    turn per cycle's relative to at least ``ROTATION_SCALE_RAD``, since a straight gait's is near zero."""
    if reference is None or other is None:
        return None
    out = {}
    for key in FIGURES:
        a, b = reference.get(key), other.get(key)
        scale = (
            None if a is None else max(abs(a), ROTATION_SCALE_RAD) if key == "net_rotation_per_cycle_rad" else abs(a)
        )
        out[key] = None if b is None or not scale else (b - a) / scale
    return out


def _check(search: Search, best: dict, plant: str | None = None) -> dict:
    """The best point re-run (on ``plant``) at the search's step and at a ``FINER_STEP`` times finer one."""
    x, period = best["x"], best["period_s"]
    dotted = search.dotted(x, period, plant)
    params = config.load(search.spec.preset, dotted=dotted)
    finer = {**dotted, "sim.timestep_s": params.sim.timestep_s / FINER_STEP}
    at_step = evaluate_gait(search.spec.preset, dotted)
    at_finer = evaluate_gait(search.spec.preset, finer)
    return {
        "figures": at_step["figures"],
        "saturated_fraction": at_step["saturated_fraction"],
        "tracking_rms_rad": at_step["tracking_rms_rad"],
        "swept_share": at_step["swept_share"],
        "status": at_step["status"],
        "error": at_step["error"],
        "finer_timestep": {
            "timestep_s": finer["sim.timestep_s"],
            "figures": at_finer["figures"],
            "relative_change": relative_changes(at_step["figures"], at_finer["figures"]),
        },
    }


def _seeds(spec: OptimiseSpec, baseline: Search, main: Search) -> tuple:
    """The best square as points of the main family, so that its search starts near the baseline's gait: for
    a Fourier family the square's series and its first harmonic alone (the ellipse it rounds to, about the
    same mean, scaled to reach the bound), for the circle family that ellipse's semi-axes and offset."""
    best = baseline.best
    if best is None or best["figures"] is None:
        return ()
    rows = start_rows(spec.preset, baseline.dotted(best["x"], best["period_s"]), spec.harmonics)
    ellipse = rows.copy()
    ellipse[3:] = 0.0
    harmonic = ellipse.copy()
    harmonic[0] = 0.0  # the ellipse about the origin: its size, the mean (the offset, which steers) kept
    ellipse[1:3] *= (spec.bound_rad - np.max(np.abs(ellipse[0]))) / fourier_peak(harmonic)
    if main.family.name == "fourier":
        points = [rows.T.reshape(-1), ellipse.T.reshape(-1)]
    else:  # circle: the semi-axes and offset of the first harmonic's ellipse
        axes = np.hypot(ellipse[1], ellipse[2])
        points = [np.array([axes[0], axes[1], ellipse[0].mean()])]
    return tuple(main.unit(main.family.repaired(x), best["period_s"]) for x in points)


def _start_gaits(spec: OptimiseSpec, main: Search) -> list[tuple[np.ndarray, float]]:
    """The SPEC's [[start]] gaits as the search evaluates them: each as a point of the search's box (its
    coordinates' ranges, the period a whole number of control periods) and its period (s)."""
    return [main.point(main.unit(start.point, start.period_s)) for start in spec.starts]


class StartResult(TypedDict):
    """A [[start]] gait as the search evaluated it (``evaluated`` false: stopped before its generation ran)."""

    start: int
    kind: str
    period_s: float
    evaluated: bool
    status: str | None
    feasible: bool | None
    figures: dict | None


def _start_results(spec: OptimiseSpec, main: Search, gaits: list[tuple[np.ndarray, float]]) -> list[StartResult]:
    """Each start gait's evaluation, found in the family search's history by its coordinates and period."""
    results: list[StartResult] = []
    for i, ((x, period), start) in enumerate(zip(gaits, spec.starts), start=1):
        coordinates = main.family.describe(x)
        entry = next(
            (
                e
                for e in main.history
                if e["period_s"] == period
                and np.allclose(list(e["coordinates"].values()), list(coordinates.values()), rtol=0.0, atol=1e-12)
            ),
            None,
        )
        results.append(
            {
                "start": i,
                "kind": start.kind,
                "period_s": period,
                "evaluated": entry is not None,
                "status": None if entry is None else entry["status"],
                "feasible": None if entry is None else entry["feasible"],
                "figures": None if entry is None else entry["figures"],
            }
        )
    return results


class Limits(TypedDict):
    speed_min_mps: float
    speed_max_mps: float | None  # None: no cap
    net_rotation_per_cycle_rad: float | None  # None: any turn
    rotation_tolerance_rad: float | None
    amplitude_max_rad: float


class Period(TypedDict):
    """The period searched within [low_s, high_s], or fixed at fixed_s (s)."""

    free: bool
    low_s: float | None
    high_s: float | None
    fixed_s: float | None


class Point(TypedDict):
    """A search's best gait: by its family's coordinates (rad), its period (s), the overrides that select it,
    its figures on the search's plant, whether it met the limits, and the objective's value there."""

    coordinates: dict[str, float]
    period_s: float
    overrides: dict
    figures: dict | None
    feasible: bool
    value: float | None


class TwinFigures(TypedDict):
    """The optimum's figures as the twin measures them (None before its check ran)."""

    speed_mps: float | None
    cost_of_transport: float | None
    distance_per_cycle_m: float | None
    net_rotation_per_cycle_rad: float | None


class Baseline(TwinFigures):
    """The best square under the same limits: half-side, diagonal offset (rad), period (s), its search."""

    family: str
    amplitude_rad: float
    offset_rad: float
    period_s: float
    evaluations: int
    value: float | None
    feasible: bool
    overrides: dict


class OptimisationSummary(TypedDict):
    """optimisation.json."""

    status: str
    message: str
    spec_file: str
    preset: str
    plant: str
    objective: str
    family: str
    harmonics: int | None
    starts: list[StartResult]  # the SPEC's [[start]] gaits, in the family search's first generation
    limits: Limits
    period: Period
    workers: int
    evaluations: int
    wall_time_s: float
    value: float | None
    optimum: Point | None
    twin: TwinFigures | None
    checks: dict[str, dict | None]
    baseline: Baseline | None


SEED_OFFSETS_RAD = (-0.06, -0.03, 0.0, 0.03, 0.06)


def _square_seeds(square: Search) -> tuple:
    """Squares of the whole and three quarters of the bound at small diagonal offsets (rad), mid-period: the
    offset steers about 0.7 rad per cycle per rad, and the imperfections turn a centred square about 0.02 rad
    per cycle, so a straight limit leaves only a sliver of the box's offsets feasible, which these span."""
    spec = square.spec
    period = spec.fixed_period_s if spec.period is None else sum(spec.period) / 2
    return tuple(
        square.unit(square.family.repaired(np.array([share * spec.bound_rad, c])), period)
        for share in (1.0, 0.75)
        for c in SEED_OFFSETS_RAD
    )


def _point(search: Search) -> Point | None:
    """The best point of a search, None before its first evaluation."""
    best = search.best
    if best is None:
        return None
    return {
        "coordinates": best["coordinates"],
        "period_s": best["period_s"],
        "overrides": search.dotted(best["x"], best["period_s"]),
        "figures": best["figures"],
        "feasible": best["feasible"],
        "value": None if best["figures"] is None else objective_value(search.spec.objective, best["figures"]),
    }


def _twin_figures(check: dict | None) -> TwinFigures:
    """The four figures of a check on the twin (None where it did not run)."""
    f = {} if check is None else check["figures"] or {}
    return {
        "speed_mps": f.get("speed_mps"),
        "cost_of_transport": f.get("cost_of_transport"),
        "distance_per_cycle_m": f.get("distance_per_cycle_m"),
        "net_rotation_per_cycle_rad": f.get("net_rotation_per_cycle_rad"),
    }


def _baseline(search: Search, check: dict | None) -> Baseline | None:
    point = _point(search)
    if point is None:
        return None
    return {
        "family": "square",
        "amplitude_rad": point["coordinates"]["amplitude_rad"],
        "offset_rad": point["coordinates"]["offset_rad"],
        "period_s": point["period_s"],
        "evaluations": len(search.history),
        "value": point["value"],
        "feasible": point["feasible"],
        "overrides": point["overrides"],
        **_twin_figures(check),
    }


def _limits(spec: OptimiseSpec) -> Limits:
    turn, tol = spec.rotation if spec.rotation is not None else (None, None)
    return {
        "speed_min_mps": spec.speed_min_mps,
        "speed_max_mps": spec.speed_max_mps,
        "net_rotation_per_cycle_rad": turn,
        "rotation_tolerance_rad": tol,
        "amplitude_max_rad": spec.bound_rad,
    }


def _period(spec: OptimiseSpec) -> Period:
    low, high = spec.period if spec.period is not None else (None, None)
    fixed = spec.fixed_period_s if spec.period is None else None
    return {"free": spec.period is not None, "low_s": low, "high_s": high, "fixed_s": fixed}


def optimise(spec: OptimiseSpec, workers: int, stop: StopToken | None = None, baseline: bool = True) -> dict:
    """The optimisation's summary (``summary``, optimisation.json) and every evaluation (``history``). The
    square's search runs first (a square SPEC's is its own baseline; ``baseline`` false: none, the family's
    search starts from its Latin hypercube alone, and the summary has no ``baseline``) and seeds the
    family's. Status
    ``completed``, or ``interrupted`` / ``terminated`` (Ctrl-C, SIGTERM) with the best point reached,
    unchecked."""
    started = time.perf_counter()
    stop = stop or StopToken()
    pool = WorkerPool(workers) if workers > 1 else None
    status, messages = "completed", {}
    checks: dict[str, dict] = {}
    with (
        tqdm(desc="optimise", unit="run", delay=2.0, leave=False, disable=None) as bar,
        pool or contextlib.nullcontext(),
    ):
        main = Search(spec, family(spec.family, spec.bound_rad, spec.harmonics), "optimum", pool, bar, stop)
        starts = _start_gaits(spec, main)
        square = main
        if spec.family != "square" and baseline:
            square = Search(spec, family("square", spec.bound_rad), "baseline", pool, bar, stop)
        searches = [main] if square is main else [square, main]
        try:
            seeds: tuple = ()
            if square is not main:
                budget = min(spec.max_evaluations, BASELINE_BUDGET_PER_COORDINATE * square.dimension)
                messages["baseline"] = square.run(budget, _square_seeds(square))
                seeds = _seeds(spec, square, main)
            elif spec.family == "square":
                seeds = _square_seeds(main)
            points = tuple(main.unit(x, period) for x, period in starts)
            messages["optimum"] = main.run(spec.max_evaluations, seeds + points)
            for search in searches:
                if search.best is not None:
                    checks[search.label] = _check(search, search.best, "twin")
                    stop.check()
        except KeyboardInterrupt as exc:
            status = stop_status(exc)
    optimum = _point(main)
    squared = square.family.name == "square"  # a search without a baseline has none
    summary: OptimisationSummary = {
        "status": status,
        "message": "; ".join(f"{k}: {v}" for k, v in messages.items()) or "stopped before a search ended",
        "spec_file": spec.file,
        "preset": spec.preset,
        "plant": spec.plant,
        "objective": spec.objective,
        "family": spec.family,
        "harmonics": spec.harmonics if spec.family == "fourier" else None,
        "starts": _start_results(spec, main, starts),
        "limits": _limits(spec),
        "period": _period(spec),
        "workers": workers,
        "evaluations": len(main.history),
        "wall_time_s": time.perf_counter() - started,
        "value": None if optimum is None else optimum["value"],
        "optimum": optimum,
        "twin": None if "optimum" not in checks else _twin_figures(checks["optimum"]),
        "checks": {"optimum": checks.get("optimum"), "baseline": checks.get(square.label) if squared else None},
        "baseline": _baseline(square, checks.get(square.label)) if squared else None,
    }
    history = [entry for search in searches for entry in search.history]
    return {"summary": summary, "history": history}
