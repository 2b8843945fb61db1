"""The low-Reynolds limit reproduces classic Purcell kinematics (docs/design.md §2.7)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controllers.gaits import make_gait
from purcell_twin.settings import config
from twin.analytic import AnalyticModel
from twin.coefficients import xi_parallel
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


def classic_body_velocity(pose, alpha, alpha_dot, lengths, xi, points=400):
    """An independent classic Purcell swimmer: resistive-force theory integrated point by point along the
    three rods (midpoint rule, ``points`` per rod), force density -xi (v_t t + 2 v_n n), and the body
    velocity (x_dot, y_dot, theta_dot) that makes the net force and torque zero, solved by least squares
    on the 3x3 system built from unit body velocities."""
    x, y, th = pose
    l0, lr, lf = lengths
    heading = {"central": th, "rear": th - alpha[0], "front": th + alpha[1]}

    def unit(a):
        return np.array([math.cos(a), math.sin(a)])

    def normal(a):
        return np.array([-math.sin(a), math.cos(a)])

    def wrench(gd, ad):
        """Net force (2) and torque about the central centre of the rods moving with body velocity gd and
        joint rates ad."""
        total = np.zeros(3)
        t0, n0 = unit(th), normal(th)
        rods = [("central", -l0 / 2, l0), ("rear", 0.0, lr), ("front", 0.0, lf)]
        for name, start, length in rods:
            s = start + (np.arange(points) + 0.5) / points * length
            a = heading[name]
            t, n = unit(a), normal(a)
            if name == "central":
                r = s[:, None] * t
                v = gd[:2] + gd[2] * (s[:, None] * n)
            elif name == "rear":  # from the rear joint at -l0/2 t0 backward along -t_r
                r = -l0 / 2 * t0 - s[:, None] * t
                w = gd[2] - ad[0]
                v = gd[:2] - l0 / 2 * gd[2] * n0 - s[:, None] * w * n
            else:  # from the front joint at +l0/2 t0 forward along t_f
                r = l0 / 2 * t0 + s[:, None] * t
                w = gd[2] + ad[1]
                v = gd[:2] + l0 / 2 * gd[2] * n0 + s[:, None] * w * n
            vt, vn = v @ t, v @ n
            f = -xi * (vt[:, None] * t + 2 * vn[:, None] * n) * (length / points)
            total[:2] += f.sum(axis=0)
            total[2] += np.sum(r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0])
        return total

    matrix = np.stack([wrench(np.eye(3)[k], np.zeros(2)) for k in range(3)], axis=1)
    return np.linalg.lstsq(matrix, -wrench(np.zeros(3), alpha_dot), rcond=None)[0]


def test_the_classic_swimmer_matches_an_independent_resistive_force_computation():
    """Preset purcell-classic (one resistance per unit length for every rod, the Stokes limit) against the
    swimmer above, integrated over one square gait by its own solve_ivp per edge. Independent in the
    kinematics (point by point instead of lumped rods), the quadrature and the solve. The midpoint rule is
    exact for the force and errs as 1 / points^2 in the torque: measured 1.7e-5 of the displacement at 100
    points and 1.1e-6 at 400, the same ratio; the tolerance is 3e-6 at 400 points. (Each link's own
    resistance instead, `per_link`, moves the swimmer 51 % farther.)"""
    params = config.load("purcell-classic", dotted={"sim.rtol": 1e-10, "sim.atol": 1e-13})
    g = params.geometry
    lengths = (g.central_length_m, g.rear_length_m, g.front_length_m)
    xi = xi_parallel(params, g.central_length_m, g.central_height_m, g.central_width_m)
    gait = square(math.pi / 4)
    ours = one_cycle(AnalyticModel(params), gait)

    def rhs(t, pose):
        alpha, alpha_dot, _ = gait(np.array([t]))
        return classic_body_velocity(pose, alpha[0], alpha_dot[0], lengths, xi)

    pose = np.zeros(3)
    edges = np.concatenate([np.sort(gait.breakpoints), [gait.period_s]])
    for a, b in zip(edges[:-1], edges[1:]):
        pose = solve_ivp(rhs, (a, b), pose, rtol=1e-10, atol=1e-13).y[:, -1]
    theirs = {"dx_m": pose[0], "dy_m": pose[1], "dtheta_rad": pose[2]}  # from the pose (0, 0, 0)
    scale = abs(theirs["dx_m"])
    assert scale > 1e-3
    for key in ("dx_m", "dy_m"):
        assert abs(ours[key] - theirs[key]) < 3e-6 * scale, (key, ours[key], theirs[key])
    assert abs(ours["dtheta_rad"] - theirs["dtheta_rad"]) < 1e-8  # both zero by symmetry to 1e-10
