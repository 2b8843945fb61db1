"""Both plants behind one interface: the same controller code drives the twin and the analytic model."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.gaits import make_gait
from twin.analytic import AnalyticModel
from twin.plant import AnalyticPlant, Plant, Shifted
from twin.sensors import joint_zeros
from twin.twin_plant import TwinPlant


def drive(plant: Plant, gait, primitives: int):
    """A controller's view: reset, then primitives run whole, one after another."""
    plant.reset(shape=gait.start)
    for _ in range(primitives):
        plant.set_reference(gait)
        plant.advance(gait.period_s)
    return plant.pose()


def test_analytic_plant_matches_the_analytic_model(prototype):
    """Advancing primitive by primitive gives the same motion as one continuous simulation (of the
    commanded gait on the links as mounted, i.e. shifted by the joints' zero offsets)."""
    gait = make_gait("square", np.pi / 4, 4.0)
    end = drive(AnalyticPlant(prototype), gait, 2)
    whole = AnalyticModel(prototype).simulate(Shifted(gait, 0.0, joint_zeros(prototype)), 2)
    np.testing.assert_allclose(end, whole.pose[-1], atol=1e-7)


def test_both_plants_swim_the_same_way(prototype):
    """Twin (motors + PD, morison) and analytic (ideal joints): same direction, within 15 % after two
    cycles (the motors' tracking lag makes the difference)."""
    gait = make_gait("square", np.pi / 4, 4.0)
    twin, analytic = drive(TwinPlant(prototype), gait, 2), drive(AnalyticPlant(prototype), gait, 2)
    assert twin[0] < -0.03 and analytic[0] < -0.03
    assert twin[0] == pytest.approx(analytic[0], rel=0.15)
