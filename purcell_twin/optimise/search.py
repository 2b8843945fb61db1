"""The search: scipy's differential evolution over a gait family's box (and the period where it is free),
seeded with a known good gait where there is one, then Nelder-Mead from the best point, every evaluation a
``gait`` run through the one evaluator on the process pool; the limits enter as a penalty that ranks every
feasible gait before every infeasible one."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import differential_evolution, minimize
from scipy.stats import qmc
from tqdm import tqdm

from purcell_twin.optimise.admissible import refused
from purcell_twin.optimise.families import Family
from purcell_twin.optimise.spec import GLOBAL_SHARE, OptimiseSpec, first_generation
from purcell_twin.runs import commands
from purcell_twin.runs.pool import WorkerPool
from purcell_twin.settings import config
from twin.stop import StopToken

INFEASIBLE = 1e6  # the penalised objective of a gait outside the limits: 1e6 (1 + its relative violation)
LARGEST_VIOLATION = 999.0  # beyond it gaits outside the limits rank alike, and all before a failed run
FAILED = 2e9  # of a run that diverged or failed
FIGURES = (
    "speed_mps",
    "cost_of_transport",
    "mechanical_cost_of_transport",
    "distance_per_cycle_m",
    "net_rotation_per_cycle_rad",
)


def cycles_for(period_s: float, min_duration_s: float, least: int) -> int:
    """Whole cycles of ``period_s`` lasting at least ``min_duration_s``, and at least ``least``."""
    return max(least, math.ceil(min_duration_s / period_s - 1e-9))


def evaluate_gait(preset: str, dotted: dict) -> dict:
    """One gait run (in a worker), its steady figures: speed (m/s), costs of transport, distance (m) and rotation
    (rad) per cycle, and on the twin each motor's fraction of the time at its supply voltage, the joints' RMS
    tracking error (rad) and the share of the asked range of motion each joint made. A gait :func:`refused` is a
    result without a run (``status`` refused, ``violation``), a diverged or failed run a result with its error:
    not an exception."""

    def run() -> dict:
        params = config.load(preset, dotted=dotted)
        refusal = refused(params)
        if refusal is not None:
            return {"status": "refused", "error": refusal[0], "violation": refusal[1]}
        return _steady_figures(params)

    empty = {"figures": None, "saturated_fraction": None, "tracking_rms_rad": None, "swept_share": None}
    return {**empty, **commands.guarded(run)}


def _steady_figures(params) -> dict:
    """The run of :func:`evaluate_gait`: its status, error, figures and (twin) motor saturation and tracking."""
    summary = commands.evaluate("gait", params)
    steady = summary["steady"]
    if summary["status"] != "completed" or steady is None:
        return {"status": "failed", "error": summary["status"]}
    motors, tracking = summary.get("motors"), summary.get("joint_tracking")
    figures = {
        "speed_mps": steady["speed_mps"],
        "cost_of_transport": steady["cost_of_transport"],
        "mechanical_cost_of_transport": steady["mechanical_cost_of_transport"],
        "distance_per_cycle_m": steady["speed_mps"] * params.gait.period_s,
        "net_rotation_per_cycle_rad": steady["dtheta_per_cycle_rad"],
    }
    return {
        "figures": figures,
        "saturated_fraction": None if motors is None else motors["saturated_fraction"],
        "tracking_rms_rad": None if tracking is None else tracking["rms_error_rad"],
        "swept_share": None if tracking is None else swept_share(tracking),
    }


def swept_share(tracking: dict) -> list[float | None]:
    """Each joint's range of motion as made, a share of the range the reference asked (None for a joint asked
    to stay still)."""
    return [swept / asked if asked > 0 else None for swept, asked in zip(tracking["swept_rad"], tracking["asked_rad"])]


MINIMISED = ("cost_of_transport", "turn_right")  # the objectives whose lower value is the better gait
FIGURE_OF = {
    "speed": "speed_mps",
    "distance_per_cycle": "distance_per_cycle_m",
    "turn_left": "net_rotation_per_cycle_rad",
    "turn_right": "net_rotation_per_cycle_rad",
}


def objective_figure(objective: str) -> str:
    """The figure an objective reads: speed_mps, cost_of_transport, distance_per_cycle_m or (to turn)
    net_rotation_per_cycle_rad."""
    return FIGURE_OF.get(objective, objective)


def objective_value(objective: str, figures: dict) -> float | None:
    """The objective's own value: speed (m/s), cost of transport (-), distance per cycle (m) or net rotation per
    cycle (rad, positive to the left)."""
    return figures[objective_figure(objective)]


def misses(spec: OptimiseSpec, figures: dict) -> dict[str, float]:
    """Each limit the gait misses (``speed``: slower than the floor; ``speed_cap``: faster than the cap; ``turn``:
    turning too much or too little per cycle), by how far relative to it (to the floor, the cap, the tolerance)."""
    out = {}
    if spec.speed_min_mps > 0 and figures["speed_mps"] < spec.speed_min_mps:
        out["speed"] = (spec.speed_min_mps - figures["speed_mps"]) / spec.speed_min_mps
    if spec.speed_max_mps is not None and figures["speed_mps"] > spec.speed_max_mps:
        out["speed_cap"] = (figures["speed_mps"] - spec.speed_max_mps) / spec.speed_max_mps
    if spec.rotation is not None:
        turn, tol = spec.rotation
        beyond = abs(figures["net_rotation_per_cycle_rad"] - turn) - tol
        if beyond > 0:
            out["turn"] = beyond / tol
    return out


def violation(spec: OptimiseSpec, figures: dict) -> float:
    """How far the gait is outside the limits, the sum of its :func:`misses` (0 inside)."""
    return sum(misses(spec, figures).values())


def penalised(spec: OptimiseSpec, result: dict) -> float:
    """What the search minimises: the objective (negated where higher is better) inside the limits, above every
    value inside them outside (the farther outside the larger), and larger still for a failed run."""
    figures = result["figures"]
    if result["status"] == "refused":
        return outside(result["violation"])
    value = None if figures is None else objective_value(spec.objective, figures)
    if value is None or not math.isfinite(value):
        return FAILED
    v = violation(spec, figures)
    if v > 0:
        return outside(v)
    return value if spec.objective in MINIMISED else -value


def outside(v: float) -> float:
    """The penalised objective of a gait ``v`` (relative) outside the limits or its family."""
    return INFEASIBLE * (1.0 + min(v, LARGEST_VIOLATION))


@dataclass
class Search:
    """One family's search on the unit box (u in [0, 1] per coordinate, the period last where it is free):
    every evaluation kept in ``history``, the best in ``best``."""

    spec: OptimiseSpec
    family: Family
    label: str
    pool: WorkerPool | None
    bar: tqdm
    stop: StopToken
    history: list = field(default_factory=list)
    best: dict | None = None
    budget: int = 0  # the evaluations :meth:`run` may make

    @property
    def dimension(self) -> int:
        return len(self.family.coordinates) + (self.spec.period is not None)

    def point(self, u) -> tuple[np.ndarray, float]:
        """The family's coordinates (repaired into the bound) and the period (s, a whole number of control
        periods) at u."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        n = len(self.family.coordinates)
        x = self.family.repaired(self.family.low + u[:n] * (self.family.high - self.family.low))
        if self.spec.period is None:
            return x, self.spec.fixed_period_s
        low, high = self.spec.period
        step = self.spec.control_period_s
        periods = min(max(round((low + u[n] * (high - low)) / step), math.ceil(low / step)), math.floor(high / step))
        return x, periods * step

    def dotted(self, x: np.ndarray, period_s: float, plant: str | None = None) -> dict:
        """The overrides of the gait at x and ``period_s``, on ``plant`` (else the SPEC's), for whole cycles that
        last at least min_duration_s (so that its steady half is past the start from rest)."""
        cycles = cycles_for(period_s, self.spec.min_duration_s, self.spec.least_cycles)
        gait = {**self.family.overrides(x), "gait.period_s": period_s, "gait.cycles": cycles}
        return {**self.spec.base(plant), **gait}

    def evaluate(self, points: list) -> list[float]:
        """The penalised objective at each u of ``points``, all at once on the pool, in their order. Stopped
        (Ctrl-C, SIGTERM), the points whose runs had finished are kept, in their order, and the stop goes on."""
        gaits = [self.point(u) for u in points]
        runs = [(self.spec.preset, self.dotted(x, period)) for x, period in gaits]
        results: dict[int, dict] = {}

        def arrived(key: int, result: dict) -> None:
            results[key] = result
            self.bar.update()

        try:
            if self.pool is None:
                for i, run in enumerate(runs):
                    arrived(i, evaluate_gait(*run))
                    self.stop.check()
            else:
                jobs = {i: (evaluate_gait, *run) for i, run in enumerate(runs)}
                self.pool.run(jobs, on_result=arrived, progress=False, stop=self.stop)
        finally:
            values = [self._keep(*gaits[i], results[i]) for i in sorted(results)]
        return values

    def _keep(self, x: np.ndarray, period_s: float, result: dict) -> float:
        """One evaluation into the history (and the best, if it is); its penalised objective."""
        value = penalised(self.spec, result)
        entry = {
            "search": self.label,
            "evaluation": len(self.history) + 1,
            "coordinates": self.family.describe(x),
            "period_s": period_s,
            "status": result["status"],
            "error": result["error"],
            "figures": result["figures"],
            "penalised": value,
            "feasible": value < INFEASIBLE,
        }
        self.history.append(entry)
        if self.best is None or value < self.best["penalised"]:
            self.best = {**entry, "x": x}
            self.bar.set_postfix({self.label: f"{value:.4g}"}, refresh=False)
        return value

    def map(self, _function, population) -> list[float]:
        """Differential evolution's ``workers``: the population evaluated on the pool (its own function, the
        objective of one point, is this search's too)."""
        return self.evaluate(list(population))

    def one(self, u) -> float:
        if len(self.history) >= self.budget:
            raise BudgetSpent
        return self.evaluate([u])[0]

    def unit(self, x: np.ndarray, period_s: float) -> np.ndarray:
        """The point of the unit box of the family's coordinates x and the period (the inverse of :meth:`point`,
        clipped into the box)."""
        u = (np.asarray(x, dtype=float) - self.family.low) / (self.family.high - self.family.low)
        if self.spec.period is not None:
            low, high = self.spec.period
            u = np.append(u, (period_s - low) / (high - low))
        return np.clip(u, 0.0, 1.0)

    def run(self, budget: int, seeds: tuple = ()) -> str:
        """Differential evolution with ``GLOBAL_SHARE`` of ``budget`` evaluations, from a seeded Latin hypercube
        whose first members are ``seeds`` (points of the unit box: a known good gait), then Nelder-Mead from its
        best point with the rest; the message of the search's end."""
        d, self.budget = self.dimension, budget
        size = first_generation(d, budget)
        generations = max(0, int(GLOBAL_SHARE * budget) // size - 1)
        population = qmc.LatinHypercube(d=d, seed=self.spec.seed).random(size)
        population[: len(seeds)] = np.asarray(seeds, dtype=float).reshape(-1, d)[: len(population)]
        de = differential_evolution(
            self.one,
            [(0.0, 1.0)] * d,
            maxiter=generations,
            tol=1e-3,
            rng=self.spec.seed,
            polish=False,
            init=population,
            updating="deferred",
            workers=self.map,
        )
        left = budget - len(self.history)
        if left <= d + 1:
            return f"differential evolution: {de.message}"
        try:
            local = minimize(
                self.one,
                de.x,
                method="Nelder-Mead",
                bounds=[(0.0, 1.0)] * d,
                options={"maxfev": left, "xatol": 1e-4, "fatol": 1e-6, "initial_simplex": _simplex(de.x, 0.05)},
            )
            message = local.message
        except BudgetSpent:
            message = "the evaluations are spent"
        return f"differential evolution: {de.message}; Nelder-Mead: {message}"


class BudgetSpent(Exception):
    """The search has made every evaluation its budget allows."""


def _simplex(u: np.ndarray, step: float) -> np.ndarray:
    """A starting simplex about u of ``step`` along each axis (inwards at the box's upper edge)."""
    points = [u]
    for k in range(len(u)):
        v = u.copy()
        v[k] = u[k] + step if u[k] + step <= 1.0 else u[k] - step
        points.append(v)
    return np.array(points)
