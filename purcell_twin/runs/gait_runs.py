"""A run is a pure function of a resolved parameter set: build the plant, run it, summarise."""

from __future__ import annotations

import os
from typing import TypedDict

from tqdm import tqdm

from controllers.gaits import gait_from_params
from purcell_twin.runs.plants import plant_kind
from purcell_twin.settings import config
from purcell_twin.settings.params import Params
from twin.errors import ConfigError
from twin.mass_properties import planar_bodies
from twin.params import whole_periods
from twin.stop import StopToken
from twin.trajectory import GaitMetrics, Trajectory, gait_summary
from twin.twin_plant import RECORD_WIDTHS, JointTracking, MotorStatistics


def swimmer_length(params: Params) -> float:
    """Tip-to-tip length of the straightened swimmer, m."""
    g = params.geometry
    return g.central_length_m + g.front_length_m + g.rear_length_m


def total_mass(params: Params) -> float:
    """The swimmer's whole mass, kg: its three bodies' (the compiled model's total, mujoco.mj_getTotalmass)."""
    return float(planar_bodies(params).mass.sum())


def energy_reason(plant: str) -> str | None:
    """Why the gait summary of a run on ``plant`` has no energy figures: None for a plant with the motors'
    model (the twin's record holds their energies), else a sentence that says why."""
    kind = plant_kind(plant)
    if kind.motors:
        return None
    return f"the {kind.name} plant prescribes its joint motion and models no motor; run on the twin for the energy"


def simulate_gait(params: Params, plant: str, keep_partial: bool = False, stop: StopToken | None = None) -> Trajectory:
    """Whole cycles of ``params.gait`` on the analytic model or the twin, with a progress bar on long runs
    (cycles done; off when stderr is not a terminal). ``keep_partial``: see ``AnalyticModel.simulate``."""
    gait = gait_from_params(params)
    cycles = params.gait.cycles
    with tqdm(total=cycles, desc="gait", unit="cycle", delay=2.0, leave=False, disable=None) as bar:

        def on_cycle(done: int) -> None:
            bar.update(done - bar.n)

        return plant_kind(plant).run_gait(params, gait, cycles, on_cycle, keep_partial, stop or StopToken())


class PlantModel(TypedDict, total=False):
    """Which model the plant ran: the analytic model's regime, or the twin's hydro model."""

    regime: str
    hydro_model: str


class PlantStatistics(TypedDict, total=False):
    """The twin's joint tracking and motors (the analytic plant has neither)."""

    joint_tracking: JointTracking
    motors: MotorStatistics


class GaitSummary(GaitMetrics, PlantModel, PlantStatistics):
    """The JSON summary of ``gait``: the run's status and plant, its metrics and the resolved parameters."""

    status: str
    plant: str
    params: dict


def check_gait_period(params: Params) -> None:
    """Refuse a gait period the plant cannot run: the twin's cycle is a whole number of its control periods."""
    if plant_kind(params.gait.plant).motors:
        whole_periods(params.gait.period_s, params.pd.period_s, "gait.period_s")


def run_gait(params: Params, stop: StopToken | None = None) -> tuple[GaitSummary, Trajectory]:
    """The gait JSON of one run on ``gait.plant`` (per-cycle metrics, totals, plant statistics, the resolved
    parameters) and its trajectory; a stopped or diverged run is summarised up to its last whole cycle."""
    check_gait_period(params)
    plant = params.gait.plant
    kind = plant_kind(plant)
    traj = simulate_gait(params, plant, keep_partial=True, stop=stop)
    model: PlantModel = {"regime": params.sim.regime} if kind.regime else {"hydro_model": params.hydro.model}
    statistics: PlantStatistics = traj.extra.get("statistics", {})
    summary: GaitSummary = {
        "status": traj.extra.get("status", "completed"),
        "plant": plant,
        **model,
        **gait_summary(traj, swimmer_length(params), total_mass(params), energy_reason(plant)),
        **statistics,
        "params": config.to_dict(params),
    }
    return summary, traj


def make_plant(params: Params, plant: str, stop: StopToken | None = None):
    """The plant named ``plant`` behind the plant interface, stopped by ``stop``'s request."""
    return plant_kind(plant).make(params, stop)


RECORD_FLOATS_PER_SAMPLE = sum(RECORD_WIDTHS.values())  # the twin's record: t, pose, velocity, joints, motors, energy
RECORD_COPIES = 3  # the record, the trajectory joined from it, and the series written from that


def memory_budget_bytes() -> int:
    """Half the memory free now (Linux), else 8 GiB: what a run's record may take."""
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def check_record_fits(field: str, value, duration_s: float, rate_hz: float) -> None:
    """Refuse, before it starts, a run whose record of ``duration_s`` at ``rate_hz`` would not fit in memory;
    ``field`` and ``value`` name the setting that makes it long."""
    need = duration_s * rate_hz * RECORD_FLOATS_PER_SAMPLE * 8 * RECORD_COPIES
    budget = memory_budget_bytes()
    if need > budget:
        raise ConfigError(
            f"{field} = {value:g}: the run's record ({duration_s:g} s at {rate_hz:g} Hz) would take "
            f"about {need / 1e9:.1f} GB, more than the {budget / 1e9:.1f} GB it may use (half the "
            "free memory); shorten the run or lower sim.sample_rate_hz"
        )
