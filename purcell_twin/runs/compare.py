"""The twin against the analytic model on one gait: ``replay`` drives the analytic model with the twin's
true joint angles (body and fluid dynamics alone), ``reference`` drives both from the gait (what the
motors and the PD change). Metrics per cycle and overall."""

from __future__ import annotations

from typing import TypedDict

import numpy as np

from controllers.gaits import gait_from_params
from purcell_twin.runs.gait_runs import energy_reason, swimmer_length, total_mass
from purcell_twin.settings.params import Params
from twin.analytic import AnalyticModel
from twin.joint_motion import JointReference, ReplayedJoints
from twin.plant import Shifted
from twin.sensors import joint_zeros
from twin.stop import StopToken
from twin.trajectory import CycleRow, GaitMetrics, Trajectory, gait_summary, per_cycle
from twin.twin_plant import RunStatistics, TwinPlant

MODES = ("replay", "reference")


def distances(a: Trajectory, b: Trajectory) -> np.ndarray:
    """Distance (m) between the two central links at each common sample."""
    n = min(len(a.t), len(b.t))
    return np.linalg.norm(a.pose[:n, :2] - b.pose[:n, :2], axis=1)


def rel_diff_displacement(twin: list[CycleRow], analytic: list[CycleRow]) -> float:
    """Mean over cycles of | |d_twin| - |d_analytic| | / |d_analytic|, d the net displacement per cycle."""
    diffs = [
        abs(np.hypot(t["dx_m"], t["dy_m"]) - np.hypot(a["dx_m"], a["dy_m"])) / np.hypot(a["dx_m"], a["dy_m"])
        for t, a in zip(twin, analytic)
    ]
    return float(np.mean(diffs))


class TwinGait(GaitMetrics, RunStatistics):
    """The twin's side of a comparison: its gait metrics, joint tracking and motors."""


class CompareSummary(TypedDict):
    """The JSON summary of ``compare``: both plants' gait metrics and how far apart they are (m, rad)."""

    mode: str
    hydro_model: str
    added_mass_form: str
    twin: TwinGait
    analytic: GaitMetrics
    rms_distance_m: float
    max_distance_m: float
    rel_diff_displacement: float
    heading_diff_rad: float


def compare(
    params: Params, mode: str = "replay", stop: StopToken | None = None
) -> tuple[CompareSummary, Trajectory, Trajectory]:
    """Both plants on ``params.gait``; the JSON summary and both trajectories."""
    gait = gait_from_params(params)
    cycles, period = params.gait.cycles, gait.period_s
    stop = stop or StopToken()
    twin = TwinPlant(params, stop).run_gait(gait, cycles, record_every=1)  # every control period, for the replay
    samples = round(period * params.pd.rate_hz)
    reference: JointReference
    if mode == "replay":
        reference = ReplayedJoints(np.arange(len(twin.t)) / params.pd.rate_hz, twin.alpha, period)
    else:
        reference = Shifted(gait, 0.0, joint_zeros(params))  # ideal joints on the links as mounted
    analytic = AnalyticModel(params, stop).simulate(reference, cycles, samples_per_cycle=samples)
    length, mass = swimmer_length(params), total_mass(params)
    d = distances(twin, analytic)
    statistics: RunStatistics = twin.extra["statistics"]
    summary: CompareSummary = {
        "mode": mode,
        "hydro_model": params.hydro.model,
        "added_mass_form": params.hydro.added_mass_form,
        "twin": {**gait_summary(twin, length, mass, energy_reason("twin")), **statistics},
        "analytic": gait_summary(analytic, length, mass, energy_reason("analytic")),
        "rms_distance_m": float(np.sqrt(np.mean(d**2))),
        "max_distance_m": float(np.max(d)),
        "rel_diff_displacement": rel_diff_displacement(per_cycle(twin), per_cycle(analytic)),
        "heading_diff_rad": float(twin.pose[-1, 2] - analytic.pose[min(len(twin.t), len(analytic.t)) - 1, 2]),
    }
    return summary, twin, analytic
