"""Invariances and limits of the inertial analytic model (docs/design.md §2.8)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.gaits import make_gait
from purcell_twin.settings import config
from tests.conftest import HoldShape
from twin.analytic import AnalyticModel
from twin.planar import point_kinematics
from twin.trajectory import per_cycle

TIGHT = {"sim.rtol": 1e-10, "sim.atol": 1e-13}


def square(a=math.pi / 4, period=4.0, direction="ccw", profile="linear"):
    return make_gait("square", a, period, direction, profile)


def test_vanishing_inertia_with_linear_drag_tends_to_stokes():
    """Masses and added mass scaled by eps -> 0, linear drag only: the inertial model relaxes to the
    kinematic one on the time scale eps m / c, so the error of one cycle shrinks in proportion to eps."""
    dotted = {"hydro.quadratic_drag": False, "hydro.added_mass": False, "sim.rtol": 1e-9, "sim.atol": 1e-12}
    stokes = per_cycle(
        AnalyticModel(config.load("symmetric", dotted={**dotted, "sim.regime": "stokes"})).simulate(square(), 1)
    )[0]["dx_m"]
    errors = []
    for eps in (1e-3, 1e-4):
        model = AnalyticModel(config.load("symmetric", dotted=dotted))
        model.inertia = model.inertia * eps
        errors.append(abs(per_cycle(model.simulate(square(), 1))[0]["dx_m"] - stokes) / abs(stokes))
    assert errors[1] < 0.02
    assert errors[1] < errors[0] / 5


def test_rate_independence_with_quadratic_drag_and_added_mass(prototype):
    """Inertia + added mass + quadratic drag only: t -> c t scales every force by 1/c^2 alike, so the
    path per cycle is the same at any period (to the integration tolerance). Both are sampled at the same
    phases, so that the sampled lateral peak-to-peak is compared at the same points of the path."""
    model = AnalyticModel(config.apply(prototype, dotted={"hydro.linear_drag": False, **TIGHT}))
    slow, fast = (per_cycle(model.simulate(square(period=T), 2, samples_per_cycle=400)) for T in (8.0, 2.0))
    for s, f in zip(slow, fast):
        for key in ("dx_m", "dy_m", "dtheta_rad", "y_peak_to_peak_m"):
            assert f[key] == pytest.approx(s[key], rel=1e-6, abs=1e-10)


def _drifted_difference(form, current=(0.012, -0.007), cycles=2):
    base = config.load(dotted={"hydro.added_mass_form": form, **TIGHT})
    still = AnalyticModel(base).simulate(square(), cycles)
    flow = config.apply(base, dotted={"fluid.current_x_mps": current[0], "fluid.current_y_mps": current[1]})
    moving = AnalyticModel(flow).simulate(square(), cycles, gd0=(*current, 0.0))
    shifted = moving.pose[:, :2] - np.outer(moving.t, current)
    return np.max(np.abs(shifted - still.pose[:, :2])), np.max(np.abs(moving.pose[:, 2] - still.pose[:, 2]))


@pytest.mark.parametrize("form", ["inertial", "kirchhoff"])
def test_galilean_invariance_under_uniform_current(form):
    """A swimmer starting with the water's velocity just drifts with it: x(t) - V t is unchanged."""
    dxy, dth = _drifted_difference(form)
    assert dxy < 1e-8 and dth < 1e-8


def test_kelasidi_form_breaks_galilean_invariance():
    """The ref [45] rotating-frame current term makes the result depend on the current itself."""
    dxy, _ = _drifted_difference("kelasidi")
    assert dxy > 1e-4


def test_mirror_symmetry(symmetric):
    """Reflecting the gait (alpha -> -alpha) mirrors the trajectory: y -> -y, theta -> -theta."""
    model = AnalyticModel(config.apply(symmetric, dotted=TIGHT))
    corners = np.array([[0.6, 0.2], [-0.3, 0.7], [-0.5, -0.4], [0.4, -0.6]])
    a = model.simulate(make_gait("polygon", 0, 3.0, corners=corners), 2)
    b = model.simulate(make_gait("polygon", 0, 3.0, corners=-corners), 2)
    np.testing.assert_allclose(b.pose[:, 0], a.pose[:, 0], atol=1e-9)
    np.testing.assert_allclose(b.pose[:, 1:], -a.pose[:, 1:], atol=1e-9)


def _energy_drift(form):
    params = config.load(
        dotted={"hydro.added_mass_form": form, "hydro.linear_drag": False, "hydro.quadratic_drag": False, **TIGHT}
    )
    model = AnalyticModel(params)
    shape = (0.5, -0.3)
    traj = model.simulate(HoldShape(shape, period_s=2.0), 1, gd0=(0.03, -0.02, 0.4))
    energy = [
        model.kinetic_energy(np.concatenate([g, shape]), np.concatenate([v, [0, 0]]))
        for g, v in zip(traj.pose, traj.velocity)
    ]
    return abs(energy[-1] - energy[0]) / energy[0], np.ptp(energy) / energy[0]


def test_kirchhoff_conserves_kinetic_energy_of_body_and_fluid():
    """Potential flow, frozen shape, no drag: 2 s of free tumbling conserves body + fluid energy."""
    end, spread = _energy_drift("kirchhoff")
    assert end < 1e-7 and spread < 1e-7


def test_inertial_form_does_not_conserve_energy():
    """Without the rotating-frame and Munk terms the same motion gains or loses energy: the check above
    is sensitive to them."""
    _, spread = _energy_drift("inertial")
    assert spread > 1e-3


def test_solver_tolerance_converged(prototype):
    """The default tolerances (rtol 1e-8) agree with rtol 1e-10. Measured: 6.1e-8 of the per-cycle
    displacement, 9.4e-9 rad of its turn; the bounds allow three times that."""
    coarse = per_cycle(AnalyticModel(prototype).simulate(square(), 3))
    fine = per_cycle(AnalyticModel(config.apply(prototype, dotted=TIGHT)).simulate(square(), 3))
    for c, f in zip(coarse, fine):
        assert c["dx_m"] == pytest.approx(f["dx_m"], rel=2e-7)
        assert c["dtheta_rad"] == pytest.approx(f["dtheta_rad"], abs=3e-8)


@pytest.mark.parametrize("profile", ["linear", "smooth"])
def test_centre_of_mass_fixed_without_fluid(prototype, profile):
    """Fluid off: no external force, so the system's centre of mass stays put, also across the velocity
    jumps of a piecewise-linear gait (the corner impulses conserve momentum)."""
    still = config.apply(prototype, dotted={"fluid.density_kg_m3": 0.0, "hydro.linear_drag": False, **TIGHT})
    model = AnalyticModel(still)
    traj = model.simulate(square(profile=profile), 2)
    masses = model.inertia[0, :3]
    com = []
    for g, a in zip(traj.pose, traj.alpha):
        pos = point_kinematics(np.concatenate([g, a]), np.zeros(5), model.half, model.body[:3], model.offset[:3])[0]
        com.append(masses @ pos / masses.sum())
    com = np.array(com)
    assert np.ptp(traj.pose[:, 0]) > 1e-3  # the central link itself does move
    assert np.max(np.abs(com - com[0])) < 1e-8  # m; integration tolerance 1e-10
