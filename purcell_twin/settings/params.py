"""The complete parameter set of a run: the robot's sections (twin.params) and the controllers'
(controllers.params), every field addressable by its dotted path."""

from __future__ import annotations

from dataclasses import dataclass

from controllers.params import Follow, Gait
from twin.params import PD, Float, Fluid, Geometry, Housing, Hydro, Materials, Mocap, Motor, Sim, section


@dataclass(frozen=True)
class Params:
    """The complete, resolved parameter set of one run."""

    geometry: Geometry = section(Geometry)
    materials: Materials = section(Materials)
    float: Float = section(Float)
    housing: Housing = section(Housing)
    motor: Motor = section(Motor)
    fluid: Fluid = section(Fluid)
    hydro: Hydro = section(Hydro)
    gait: Gait = section(Gait)
    pd: PD = section(PD)
    sim: Sim = section(Sim)
    follow: Follow = section(Follow)
    mocap: Mocap = section(Mocap)
