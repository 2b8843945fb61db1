"""Planar kinematics of the three-link chain and the per-element fluid loads, shared by both plants.

Generalised coordinates q = (x, y, theta, alpha1, alpha2): the central link's centre and heading, the rear
joint angle alpha1 and the front joint angle alpha2. Link headings: theta_rear = theta - alpha1,
theta_front = theta + alpha2, so a positive angle folds either arm toward the central link's +y side
(alpha1 = alpha2 > 0 is a C shape). Each body's tangent t points from rear to front along the chain.

The functions are compiled with numba (they run once per physics step of the twin and once per
right-hand-side evaluation of the analytic model, where numpy's per-call overhead would dominate).
"""

from __future__ import annotations

import dataclasses
import math
from enum import IntEnum

import numpy as np
from numba import njit

from twin.params import LinkCoefficients

NQ = 5


class Form(IntEnum):
    """The added-mass velocity terms of the fluid loads (docs/design.md §2.3)."""

    INERTIAL = 0  # none: the Morison form
    KIRCHHOFF = 1  # potential flow
    KELASIDI = 2  # ref [45]'s rotating-frame current term
    COMPLETION = 3  # Kirchhoff's terms that MuJoCo's native ellipsoid model leaves out


FORMS = {
    "none": Form.INERTIAL,
    "inertial": Form.INERTIAL,
    "kirchhoff": Form.KIRCHHOFF,
    "kelasidi": Form.KELASIDI,
    "completion": Form.COMPLETION,
}  # by the name hydro.added_mass_form gives
# rows of the coefficient table passed to planar_terms: the per-link coefficients of twin.params, in order
COEFFICIENTS = tuple(f.name for f in dataclasses.fields(LinkCoefficients))
C_T, C_N, C_T_LIN, C_N_LIN, MU_T, MU_N, LAMBDA1, LAMBDA2, LAMBDA3 = (
    COEFFICIENTS.index(name)
    for name in ("c_t", "c_n", "c_t_lin", "c_n_lin", "mu_t", "mu_n", "lambda1", "lambda2", "lambda3")
)


@njit(cache=True)
def _body_angle_row(b: int, k: int) -> float:
    """d(omega_b)/d(qdot_k) for body b (0 central, 1 rear, 2 front)."""
    if k == 2:
        return 1.0
    if b == 1 and k == 3:
        return -1.0
    if b == 2 and k == 4:
        return 1.0
    return 0.0


@njit(cache=True)
def point_kinematics(q, qd, half, body, offset):
    """Positions (k,2), headings (k,), Jacobians d(v_x, v_y, omega)/d(qdot) (k,3,5), velocities (k,3) and
    velocity-product accelerations Jdot qdot (k,3) of points fixed on the bodies at ``offset`` (body frame)."""
    l0, lr, lf = half[0], half[1], half[2]
    ang = np.array([q[2], q[2] - q[3], q[2] + q[4]])
    om = np.array([qd[2], qd[2] - qd[3], qd[2] + qd[4]])
    c, s = np.cos(ang), np.sin(ang)
    org = np.zeros((3, 2))
    jl = np.zeros((3, 2, NQ))
    bias = np.zeros((3, 2))
    for b in range(3):
        jl[b, 0, 0] = 1.0
        jl[b, 1, 1] = 1.0
        org[b, 0], org[b, 1] = q[0], q[1]
    # rear centre p0 - l0 t0 - lr t_r, front centre p0 + l0 t0 + lf t_f; dt/dangle = n = (-s, c)
    for b, lb, sign in ((1, lr, -1.0), (2, lf, 1.0)):
        for i, (ti0, tib, ni0, nib) in enumerate(((c[0], c[b], -s[0], -s[b]), (s[0], s[b], c[0], c[b]))):
            org[b, i] += sign * (l0 * ti0 + lb * tib)
            jl[b, i, 2] = sign * (l0 * ni0 + lb * nib)
            jl[b, i, 3 if b == 1 else 4] = lb * nib
            bias[b, i] = -sign * (l0 * om[0] ** 2 * ti0 + lb * om[b] ** 2 * tib)
    k = body.shape[0]
    pos = np.empty((k, 2))
    heading = np.empty(k)
    jac = np.zeros((k, 3, NQ))
    vel = np.zeros((k, 3))
    acc = np.zeros((k, 3))
    for p in range(k):
        b = body[p]
        dx = c[b] * offset[p, 0] - s[b] * offset[p, 1]
        dy = s[b] * offset[p, 0] + c[b] * offset[p, 1]
        pos[p, 0], pos[p, 1] = org[b, 0] + dx, org[b, 1] + dy
        heading[p] = ang[b]
        for j in range(NQ):
            w = _body_angle_row(b, j)
            jac[p, 0, j] = jl[b, 0, j] - dy * w
            jac[p, 1, j] = jl[b, 1, j] + dx * w
            jac[p, 2, j] = w
        for i in range(3):
            v = 0.0
            for j in range(NQ):
                v += jac[p, i, j] * qd[j]
            vel[p, i] = v
        acc[p, 0] = bias[b, 0] - om[b] ** 2 * dx
        acc[p, 1] = bias[b, 1] - om[b] ** 2 * dy
    return pos, heading, jac, vel, acc


@njit(cache=True)
def element_load(heading, vx, vy, w, cur_x, cur_y, co, form):
    """Drag plus the velocity-dependent added-mass terms on one element, world frame (F_x, F_y, tau).

    ``co`` holds the element's coefficients (rows C_T..LAMBDA3). The added-mass acceleration term
    -M_A a is not here: it is in the mass matrix. ``form``: a ``Form``.
    """
    c, s = math.cos(heading), math.sin(heading)
    rx, ry = vx - cur_x, vy - cur_y
    u_t, u_n = c * rx + s * ry, -s * rx + c * ry
    f_t = -(co[C_T_LIN] * u_t + co[C_T] * abs(u_t) * u_t)
    f_n = -(co[C_N_LIN] * u_n + co[C_N] * abs(u_n) * u_n)
    tau = -(co[LAMBDA2] * w + co[LAMBDA3] * abs(w) * w)
    mu_t, mu_n = co[MU_T], co[MU_N]
    if form == Form.KIRCHHOFF:
        f_t += (mu_n - mu_t) * w * u_n
        f_n += (mu_n - mu_t) * w * u_t
        tau -= (mu_n - mu_t) * u_t * u_n
    elif form == Form.KELASIDI:
        f_t += mu_t * w * (-s * cur_x + c * cur_y)
        f_n -= mu_n * w * (c * cur_x + s * cur_y)
    elif form == Form.COMPLETION:
        f_t -= mu_t * w * u_n
        f_n += mu_n * w * u_t
    return c * f_t - s * f_n, s * f_t + c * f_n, tau


@njit(cache=True)
def planar_terms(q, qd, half, body, offset, inertia, co, loaded, current, form):
    """Generalised mass matrix M = sum J^T W J (5x5), velocity-product term h = sum J^T W Jdot qdot (5,)
    and fluid load Q = sum J^T F (5,) over the points.

    ``inertia`` (3,k) is each point's (m_t, m_n, j): mass along and across its body's axis and yaw inertia
    (bodies: m_t = m_n = m; fluid elements: the added mass mu_t, mu_n, lambda1). Points with ``loaded``
    true also get the fluid load of their coefficients ``co`` (9,k).
    """
    pos, heading, jac, vel, acc = point_kinematics(q, qd, half, body, offset)
    mass = np.zeros((NQ, NQ))
    h = np.zeros(NQ)
    load = np.zeros(NQ)
    for p in range(body.shape[0]):
        c, s = math.cos(heading[p]), math.sin(heading[p])
        mt, mn = inertia[0, p], inertia[1, p]
        # W, the point's inertia in the world frame: [[wxx, wxy, 0], [wxy, wyy, 0], [0, 0, j]]
        wxx, wxy, wyy, wj = mt * c * c + mn * s * s, (mt - mn) * c * s, mt * s * s + mn * c * c, inertia[2, p]
        for i in range(NQ):  # J^T W, row i, then its products with J and with Jdot qdot (explicit: 3x5)
            jw0 = jac[p, 0, i] * wxx + jac[p, 1, i] * wxy
            jw1 = jac[p, 0, i] * wxy + jac[p, 1, i] * wyy
            jw2 = jac[p, 2, i] * wj
            for j in range(NQ):
                mass[i, j] += jw0 * jac[p, 0, j] + jw1 * jac[p, 1, j] + jw2 * jac[p, 2, j]
            h[i] += jw0 * acc[p, 0] + jw1 * acc[p, 1] + jw2 * acc[p, 2]
        if loaded[p]:
            fx, fy, tau = element_load(
                heading[p], vel[p, 0], vel[p, 1], vel[p, 2], current[0], current[1], co[:, p], form
            )
            for j in range(NQ):
                load[j] += jac[p, 0, j] * fx + jac[p, 1, j] * fy + jac[p, 2, j] * tau
    return mass, h, load
