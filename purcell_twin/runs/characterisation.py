"""The follower's primitives characterised on a plant before a run, from its recorded truth (as a tank with a
precise tracker would measure them), then given their roles by the controllers."""

from __future__ import annotations

import numpy as np

from controllers.gaits import PolygonGait
from controllers.primitives import CHARACTERISATION_CYCLES, Primitive, assign_roles, candidate_gaits
from twin.se2 import relative


def characterise(plant, gait: PolygonGait) -> tuple[np.ndarray, np.ndarray]:
    """Run a gait from rest on the plant; the body-frame profile of its last cycle (times, motions)."""
    plant.reset(shape=gait.start)
    for _ in range(CHARACTERISATION_CYCLES):
        plant.set_reference(gait)
        plant.advance(gait.period_s)
    traj = plant.trajectory()
    t0 = traj.t[-1] - gait.period_s
    last = traj.t >= t0 - 1e-9
    return traj.t[last] - t0, relative(traj.pose[last][0], traj.pose[last])


def library(plant, amplitude_rad: float, period_s: float) -> dict[str, Primitive]:
    """Every candidate gait characterised on ``plant``, and the follower's library chosen from them."""
    measured = {
        name: Primitive(name, gait, *characterise(plant, gait))
        for name, gait in candidate_gaits(amplitude_rad, period_s).items()
    }
    return assign_roles(measured)
