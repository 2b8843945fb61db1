"""The plants by name, the one place a plant's name is looked up: what each is built from, how it runs whole
gait cycles, and which options apply to it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from purcell_twin.settings.params import Params
from twin.analytic import AnalyticModel
from twin.errors import ConfigError
from twin.plant import AnalyticPlant, Shifted
from twin.sensors import joint_zeros
from twin.stop import StopToken
from twin.trajectory import Trajectory
from twin.twin_plant import TwinPlant, check_regime


def _analytic_gait(params: Params, gait, cycles: int, on_cycle, keep_partial: bool, stop: StopToken) -> Trajectory:
    """The analytic model's joints follow the gait exactly, on the links as mounted (their zero offsets)."""
    reference = Shifted(gait, 0.0, joint_zeros(params))
    return AnalyticModel(params, stop).simulate(reference, cycles, on_cycle=on_cycle, keep_partial=keep_partial)


def _twin_gait(params: Params, gait, cycles: int, on_cycle, keep_partial: bool, stop: StopToken) -> Trajectory:
    return TwinPlant(params, stop).run_gait(gait, cycles, on_cycle=on_cycle, keep_partial=keep_partial)


def _any_regime(params: Params) -> None:
    """The analytic model runs either regime."""


@dataclass(frozen=True)
class PlantKind:
    """A plant: ``make(params, stop)`` builds it behind the plant interface and ``run_gait(params, gait,
    cycles, on_cycle, keep_partial, stop)`` runs whole cycles of a gait on it (``stop``: the run's stop
    token); ``check`` refuses a parameter set it cannot run; ``motors``: its joints are driven by the motors'
    model (the twin), else they follow their reference exactly; ``regime`` and ``hydro``: whether
    ``sim.regime`` or ``hydro.model`` choose its model."""

    name: str
    make: Callable[[Params, StopToken | None], Any]
    run_gait: Callable[..., Trajectory]
    check: Callable[[Params], None]
    motors: bool
    regime: bool
    hydro: bool


PLANTS = {
    "analytic": PlantKind(
        "analytic", AnalyticPlant, _analytic_gait, _any_regime, motors=False, regime=True, hydro=False
    ),
    "twin": PlantKind("twin", TwinPlant, _twin_gait, check_regime, motors=True, regime=False, hydro=True),
}


def plant_kind(name: str) -> PlantKind:
    """The plant named ``name`` (a parameter's value: gait.plant, follow.plant)."""
    try:
        return PLANTS[name]
    except KeyError:
        raise ConfigError(f"plant {name!r}: expected one of {', '.join(PLANTS)}") from None
