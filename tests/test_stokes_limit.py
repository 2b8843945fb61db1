"""The low-Reynolds limit reproduces classic Purcell kinematics (DESIGN section 2, 'Stokes limit')."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.gaits import make_gait
from twin import config
from twin.analytic import AnalyticModel
from twin.trajectory import per_cycle

TIGHT = {"sim.rtol": 1e-11, "sim.atol": 1e-14, "sim.regime": "stokes"}


@pytest.fixture(scope="module")
def model():
    return AnalyticModel(config.load("symmetric", dotted=TIGHT))


def square(a, direction="ccw", period=4.0):
    return make_gait("square", a, period, direction, joint_limit_rad=math.pi)


def one_cycle(model, gait):
    return per_cycle(model.simulate(gait, 1, samples_per_cycle=200))[0]


def test_square_gait_translates_only(model):
    """Equal lateral links: by the fore-aft symmetry of the square, net y and rotation vanish.
    Tolerance 1e-9 of the swimmer length: the integrator's tolerance is 1e-11."""
    c = one_cycle(model, square(math.pi / 4))
    length = 0.0405 + 2 * 0.14764
    assert abs(c["dx_m"]) > 1e-3
    assert abs(c["dy_m"]) < 1e-9 * length
    assert abs(c["dtheta_rad"]) < 1e-9


def test_reversed_traversal_reverses_motion(model):
    ccw, cw = one_cycle(model, square(0.6, "ccw")), one_cycle(model, square(0.6, "cw"))
    assert cw["dx_m"] == pytest.approx(-ccw["dx_m"], rel=1e-7)


def test_kinematic_model_is_rate_independent(model):
    """Stokes kinematics are geometric: the same loop at any speed gives the same displacement."""
    slow, fast = one_cycle(model, square(0.5, period=20.0)), one_cycle(model, square(0.5, period=0.5))
    assert fast["dx_m"] == pytest.approx(slow["dx_m"], rel=1e-7)


def _connection(model, alpha):
    """Body-frame local connection A(alpha) (3x2), with g_dot = -A alpha_dot at theta = 0."""
    q = np.array([0.0, 0.0, 0.0, *alpha])
    return -np.stack([model.stokes_velocity(q, e) for e in np.eye(2)], axis=1)


def _bracket(x, y):
    """se(2) Lie bracket of body velocities (u, v, omega)."""
    return np.array([-x[2] * y[1] + y[2] * x[1], x[2] * y[0] - y[2] * x[0], 0.0])


def test_small_amplitude_displacement_follows_curvature(model):
    """Net displacement of a small loop = -(enclosed area) x (curvature of the connection at alpha = 0),
    curvature = dA2/da1 - dA1/da2 - [A1, A2] (second-order Magnus expansion of g_dot = g xi).
    The coefficient is computed here by finite differences of A alone, independently of the integrator;
    the loop result differs from it by O(a^2), so a = 0.01 rad agrees to well under 1 %."""
    h = 1e-5
    a0 = _connection(model, (0.0, 0.0))
    d_da1 = (_connection(model, (h, 0.0)) - _connection(model, (-h, 0.0))) / (2 * h)
    d_da2 = (_connection(model, (0.0, h)) - _connection(model, (0.0, -h))) / (2 * h)
    curvature = d_da1[:, 1] - d_da2[:, 0] - _bracket(a0[:, 0], a0[:, 1])
    for a in (0.01, 0.02):
        area = (2 * a) ** 2
        c = one_cycle(model, square(a))
        assert c["dx_m"] == pytest.approx(-area * curvature[0], rel=3e-3 * (a / 0.01) ** 2)


def test_direction_reverses_at_large_amplitude(model):
    """Classic Purcell result: beyond about 2 rad the same traversal sense swims the other way."""
    small, large = one_cycle(model, square(1.0)), one_cycle(model, square(2.4))
    assert small["dx_m"] * large["dx_m"] < 0
