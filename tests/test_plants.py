"""Both plants behind one interface: the same controller code drives the twin and the analytic model."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.gaits import make_gait
from purcell_twin.settings import config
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
    """Twin (motors + PD, morison) and analytic (ideal joints): the same direction and, after two cycles,
    the same distance within 6 % (measured 2.2 %, the twin short); the motors' tracking lag makes the
    difference: with the PD's gains 4 times stiffer the twin tracks closer and comes within a quarter of
    that (measured 0.12 %; 7.0 % at half the gains, 0.67 % at twice). A twin without its added mass is 7 %
    off the other way, one with 10 % less normal drag 10 %."""
    gait = make_gait("square", np.pi / 4, 4.0)
    twin, analytic = drive(TwinPlant(prototype), gait, 2), drive(AnalyticPlant(prototype), gait, 2)
    assert twin[0] < -0.03 and analytic[0] < -0.03
    assert twin[0] == pytest.approx(analytic[0], rel=0.06)
    pd = prototype.pd
    stiff = config.apply(
        prototype, dotted={"pd.kp_v_per_rad": 4 * pd.kp_v_per_rad, "pd.kd_v_s_per_rad": 4 * pd.kd_v_s_per_rad}
    )
    closer = drive(TwinPlant(stiff), gait, 2)
    assert abs(closer[0] - analytic[0]) < 0.25 * abs(twin[0] - analytic[0])


def test_every_joint_reference_implements_the_protocol(prototype):
    """Gaits, the primitives' gaits, replayed joints, shifted references and the tests' held shape."""
    from controllers.gaits import gait_from_params, make_gait
    from controllers.primitives import candidate_gaits
    from tests.conftest import HoldShape
    from twin.joint_motion import JointReference, ReplayedJoints
    from twin.plant import Shifted

    gait = gait_from_params(prototype)
    references = [
        gait,
        make_gait("circle", 0.5, 2.0),
        *candidate_gaits(1.4, 2.0).values(),
        ReplayedJoints(np.linspace(0, 1, 11), np.zeros((11, 2)), 1.0),
        Shifted(gait, 0.0, np.full(2, 0.03)),
        HoldShape((0.1, 0.2)),
    ]
    for reference in references:
        assert isinstance(reference, JointReference), type(reference).__name__
        alpha, alpha_dot, alpha_ddot = reference(np.array([0.0, 0.25]))
        assert alpha.shape == alpha_dot.shape == alpha_ddot.shape == (2, 2)
        np.testing.assert_allclose(reference(0.0)[0], reference.start, atol=1e-12)


@pytest.mark.parametrize("estimate", ["ellipsoid", "strip"])
def test_both_plants_see_the_same_effect_of_the_float_added_mass(prototype, estimate):
    """The float's added mass, in the analytic model's mass matrix and in the twin's data.M, changes the
    distance of a square gait's cycles 3-4 (past the start) alike on both plants: the changes measured 0.8 %
    (ellipsoid) and 1.2 % (strip) apart (the motors' lag changes the shape path a little), for changes of
    1.8 % and 8 % of the distance; the float's added mass left out of one plant puts them 100 % apart."""
    gait = make_gait("square", np.pi / 4, 4.0)

    def distance_of_cycles_3_and_4(plant: Plant) -> float:
        start = drive(plant, gait, 2)
        for _ in range(2):
            plant.set_reference(gait)
            plant.advance(gait.period_s)
        return float(np.hypot(*(plant.pose()[:2] - start[:2])))

    change = {}
    for plant_class in (TwinPlant, AnalyticPlant):
        with_float, without = (
            distance_of_cycles_3_and_4(plant_class(config.apply(prototype, dotted={"hydro.float_added_mass": m})))
            for m in (estimate, "none")
        )
        change[plant_class] = with_float - without
        assert abs(change[plant_class]) > 0.01 * without
    assert change[TwinPlant] == pytest.approx(change[AnalyticPlant], rel=0.05)
