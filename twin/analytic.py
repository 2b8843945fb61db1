"""The analytic swimmer model of docs/design.md §2: prescribed joint angles, central-link pose integrated.

Regime ``inertial``: rigid bodies plus per-element added mass (in the mass matrix), linear and quadratic
drag and a uniform current; M_gg(q) g_ddot = Q_g - h_g - M_galpha alpha_ddot. Regime ``stokes``: the
classic low-Reynolds kinematic model g_dot = -A(alpha) alpha_dot with resistive-force drag only
(xi_perp = 2 xi_par). Both are integrated with scipy's ``odeint`` (LSODA, from ODEPACK) edge by edge, the
right-hand side compiled whole, the joints' motion included. A piecewise-linear gait has joint-velocity
jumps at its corners; there the body velocity jumps by the impulse balance M_gg dg_dot = -M_galpha
d(alpha_dot) (drag is finite, so it does no work over the instant).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.integrate import ODEintWarning, odeint

from twin.coefficients import ELEMENT_BODY, element_coefficients
from twin.errors import SimulationDiverged, stop_status
from twin.joint_motion import motion_at
from twin.mass_properties import planar_bodies
from twin.params import Robot
from twin.planar import FORMS, planar_terms
from twin.stop import StopToken
from twin.trajectory import Trajectory

START_TOLERANCE = 1e-9  # a sample this close to an edge's start (a fraction of the edge) is taken at the start


@dataclass
class AnalyticModel:
    """The swimmer's equations of motion for one resolved parameter set; ``stop`` is the token whose request
    stops a simulation between cycles (a fresh one: never)."""

    params: Robot
    stop: StopToken = field(default_factory=StopToken)

    def __post_init__(self):
        p = self.params
        g = p.geometry
        bodies = planar_bodies(p)
        self.co = element_coefficients(p)
        self.half = np.array([g.central_length_m, g.rear_length_m, g.front_length_m]) / 2
        n_el = len(ELEMENT_BODY)
        # points 0..2: the bodies' centres of mass; points 3..6: the fluid elements (at the link centres)
        self.body = np.concatenate([[0, 1, 2], ELEMENT_BODY]).astype(np.int64)
        self.offset = np.concatenate([bodies.com, np.zeros((n_el, 2))])
        self.inertia = np.array(
            [
                np.concatenate([bodies.mass, self.co.mu_t]),
                np.concatenate([bodies.mass, self.co.mu_n]),
                np.concatenate([bodies.inertia_zz, self.co.lambda1]),
            ]
        )
        self.table = np.concatenate([np.zeros((9, 3)), self.co.table], axis=1)
        self.loaded = np.array([False] * 3 + [True] * n_el)
        self.current = np.array([p.fluid.current_x_mps, p.fluid.current_y_mps])
        self.form = int(FORMS[p.hydro.added_mass_form])  # a plain int: numba dispatches an enum slowly
        # low-Reynolds resistance of the three links: (c_t_lin, c_n_lin, lambda2)
        self.resistance = np.array([self.co.c_t_lin[:3], self.co.c_n_lin[:3], self.co.lambda2[:3]])
        # the low-Reynolds model's arguments of planar_terms: the three links' resistance in place of inertia;
        # every array C-contiguous, so that numba compiles and caches one version of planar_terms
        self._stokes_arguments = (
            self.half,
            np.ascontiguousarray(self.body[3:6]),
            np.ascontiguousarray(self.offset[3:6]),
            self.resistance,
            np.ascontiguousarray(self.table[:, 3:6]),
            np.zeros(3, dtype=bool),
            self.current,
        )
        self.dynamics(np.zeros(5), np.zeros(5))  # compile (start-up, not run time)

    @property
    def _arguments(self) -> tuple:
        """The model's arguments of planar_terms and the compiled right-hand side (after q, qd)."""
        return self.half, self.body, self.offset, self.inertia, self.table, self.loaded, self.current, self.form

    # -- the equations -------------------------------------------------------------------------------
    def dynamics(self, q: np.ndarray, qd: np.ndarray):
        """Mass matrix M (5x5, bodies plus added mass), velocity-product term h and fluid load Q (5,)."""
        return planar_terms(q, qd, *self._arguments)

    def body_acceleration(self, q, qd, alpha_ddot):
        """g_ddot of the central link with the joints prescribed."""
        return _body_acceleration(q, qd, alpha_ddot, *self._arguments)

    def kinetic_energy(self, q, qd) -> float:
        """Kinetic energy of the bodies plus the fluid's added mass, J."""
        mass, _, _ = self.dynamics(q, qd)
        return 0.5 * qd @ mass @ qd

    def stokes_velocity(self, q, alpha_dot):
        """g_dot of the low-Reynolds kinematic model (net fluid force and torque zero, RFT drag only)."""
        return _stokes_velocity(q, alpha_dot, *self._stokes_arguments)

    # -- integration ---------------------------------------------------------------------------------
    def simulate(
        self,
        gait,
        cycles: int,
        g0=(0.0, 0.0, 0.0),
        gd0=None,
        regime: str | None = None,
        samples_per_cycle: int | None = None,
        on_cycle=None,
        keep_partial: bool = False,
    ) -> Trajectory:
        """Run whole gait cycles from the pose g0 at rest (or with body velocity gd0); sampled trajectory.
        ``on_cycle(k)`` is called after each cycle. With ``keep_partial``, Ctrl-C or a divergence stops at
        the last whole cycle (the trajectory's ``extra["status"]`` says ``interrupted`` or
        ``diverged: ...``) instead of raising."""
        p = self.params
        regime = regime or p.sim.regime
        period = gait.period_s
        n_per = samples_per_cycle or max(4, int(round(period * p.sim.sample_rate_hz)))
        t_grid = np.concatenate(
            [np.linspace(k * period, (k + 1) * period, n_per + 1)[:-1] for k in range(cycles)] + [[cycles * period]]
        )
        breaks = np.unique(np.concatenate([gait.breakpoints % period, [0.0]]))
        edges = np.concatenate([k * period + breaks for k in range(cycles)] + [[cycles * period]])
        state = np.concatenate([g0, np.zeros(3) if gd0 is None else gd0]).astype(float)
        if regime == "stokes":
            state = state[:3]
        gait(0.0)  # compile the gait before the clock starts
        start = time.perf_counter()
        out = np.empty((len(t_grid), len(state)))
        done, status = 0, "completed"
        try:
            for k in range(cycles):
                self.stop.check()
                rows = slice(k * n_per, (k + 1) * n_per + (k == cycles - 1))
                mine = edges[(edges >= k * period - 1e-12) & (edges <= (k + 1) * period + 1e-12)]
                out[rows], state = self.integrate(
                    gait, mine, t_grid[rows], state, regime, alpha_dot_before=np.zeros(2) if k == 0 else None
                )
                done = k + 1
                if on_cycle is not None:
                    on_cycle(done)
        except (KeyboardInterrupt, SimulationDiverged) as exc:
            if not keep_partial:
                raise
            status = stop_status(exc)
        n = done * n_per + 1
        out[n - 1] = state  # the end of the last whole cycle
        t_grid, out = t_grid[:n], out[:n]
        wall = time.perf_counter() - start
        alpha, alpha_dot, _ = gait(t_grid)
        pose = out[:, :3]
        vel = (
            out[:, 3:]
            if regime == "inertial"
            else np.array(
                [self.stokes_velocity(np.concatenate([pose[i], alpha[i]]), alpha_dot[i]) for i in range(len(t_grid))]
            )
        )
        return Trajectory(
            t=t_grid,
            pose=pose,
            velocity=vel,
            alpha=alpha,
            alpha_ref=alpha,
            cycle_period_s=period,
            cycles=done,
            wall_time_s=wall,
            extra={"status": status},
        )

    def integrate(self, gait, edges, t_grid, state, regime, alpha_dot_before=None):
        """Integrate between successive ``edges`` (where the joint motion may jump), sampling at ``t_grid``;
        ``alpha_dot_before`` is the joint velocity just before edges[0]. Returns samples and the end state."""
        p = self.params
        rhs, model = (_stokes_rhs, self._stokes_arguments) if regime == "stokes" else (_inertial_rhs, self._arguments)
        arguments = (*gait.motion.arguments, *model)
        out = np.empty((len(t_grid), len(state)))
        for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
            if regime == "inertial":
                state = self._corner_impulse(gait, a, state, alpha_dot_before if i == 0 else None)
            last = i == len(edges) - 2
            mask = (t_grid >= a) & ((t_grid <= b) if last else (t_grid < b))
            times = np.concatenate([[a], t_grid[mask], [b]])
            times[times - a < START_TOLERANCE * (b - a)] = a  # LSODA cannot start toward a time a rounding away
            with warnings.catch_warnings():  # a failure is raised below, with odeint's message
                warnings.simplefilter("ignore", ODEintWarning)
                samples, info = odeint(
                    rhs, state, times, args=arguments, tfirst=True, rtol=p.sim.rtol, atol=p.sim.atol, full_output=True
                )
            if info["message"] != "Integration successful." or not np.all(np.isfinite(samples)):
                raise SimulationDiverged(f"analytic model failed: {info['message']}", float(a), state)
            out[mask] = samples[1:-1]
            state = samples[-1]
        return out, state

    def _corner_impulse(self, gait, t, state, before=None):
        eps = 1e-9 * gait.period_s
        (_, prior, _), (alpha, after, _) = gait(t - eps), gait(t + eps)
        before = prior if before is None else before
        jump = after - before
        if not np.any(jump):
            return state
        q = np.concatenate([state[:3], alpha])
        mass, _, _ = self.dynamics(q, np.concatenate([state[3:], before]))
        new = state.copy()
        new[3:] += np.linalg.solve(mass[:3, :3], -mass[:3, 3:] @ jump)
        return new


@njit(cache=True)
def _body_acceleration(q, qd, alpha_ddot, half, body, offset, inertia, table, loaded, current, form):
    """g_ddot (3,) of the central link with the joints prescribed: M_gg g_ddot = Q_g - h_g - M_galpha alpha_ddot."""
    mass, bias, load = planar_terms(q, qd, half, body, offset, inertia, table, loaded, current, form)
    rhs = np.empty(3)
    for i in range(3):
        rhs[i] = load[i] - bias[i] - mass[i, 3] * alpha_ddot[0] - mass[i, 4] * alpha_ddot[1]
    return np.linalg.solve(np.ascontiguousarray(mass[:3, :3]), rhs)


@njit(cache=True)
def _stokes_velocity(q, alpha_dot, half, body, offset, resistance, table, loaded, current):
    """g_dot (3,) of the low-Reynolds kinematic model: K_gg (g_dot - (V, 0)) = -K_galpha alpha_dot, with the
    resistance matrix K = sum J^T R J of the links."""
    k, _, _ = planar_terms(q, np.zeros(5), half, body, offset, resistance, table, loaded, current, 0)
    rhs = np.empty(3)
    for i in range(3):
        rhs[i] = -k[i, 3] * alpha_dot[0] - k[i, 4] * alpha_dot[1]
    rate = np.linalg.solve(np.ascontiguousarray(k[:3, :3]), rhs)
    rate[0] += current[0]
    rate[1] += current[1]
    return rate


@njit(cache=True)
def _inertial_rhs(t, state, starts, poly, harmonic, omega, periodic, shift, *model):
    """d(g, g_dot)/dt of the inertial regime, the joints on their motion (twin.joint_motion)."""
    q, qd, alpha_ddot = np.empty(5), np.empty(5), np.empty(2)
    motion_at(t, starts, poly, harmonic, omega, periodic, shift, q[3:], qd[3:], alpha_ddot)
    q[:3], qd[:3] = state[:3], state[3:]
    rate = np.empty(6)
    rate[:3] = state[3:]
    rate[3:] = _body_acceleration(q, qd, alpha_ddot, *model)
    return rate


@njit(cache=True)
def _stokes_rhs(t, pose, starts, poly, harmonic, omega, periodic, shift, *model):
    """d(g)/dt of the low-Reynolds regime, the joints on their motion."""
    q, alpha_dot, alpha_ddot = np.empty(5), np.empty(2), np.empty(2)
    motion_at(t, starts, poly, harmonic, omega, periodic, shift, q[3:], alpha_dot, alpha_ddot)
    q[:3] = pose
    return _stokes_velocity(q, alpha_dot, *model)
