"""The analytic swimmer model of DESIGN section 2: prescribed joint angles, central-link pose integrated.

Regime ``inertial``: rigid bodies plus per-element added mass (in the mass matrix), linear and quadratic
drag and a uniform current; M_gg(q) g_ddot = Q_g - h_g - M_galpha alpha_ddot, integrated with scipy's
``solve_ivp`` (RK45, Dormand-Prince) edge by edge. A piecewise-linear gait has joint-velocity jumps at its corners;
there the body velocity jumps by the impulse balance M_gg dg_dot = -M_galpha d(alpha_dot) (drag is finite,
so it does no work over the instant). Regime ``stokes``: the classic low-Reynolds kinematic model
g_dot = -A(alpha) alpha_dot with resistive-force drag only (xi_perp = 2 xi_par).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from twin import stop
from twin.coefficients import ELEMENT_BODY, element_coefficients
from twin.errors import SimulationDiverged, stop_status
from twin.mass_properties import planar_bodies
from twin.params import Params
from twin.planar import FORMS, planar_terms
from twin.trajectory import Trajectory


@dataclass
class AnalyticModel:
    """The swimmer's equations of motion for one resolved parameter set."""

    params: Params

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
        # low-Reynolds resistance of the three links: (c_t_lin, c_n_lin, lambda2) in place of inertia. Every
        # array planar_terms gets is C-contiguous, as in dynamics, so that numba compiles and caches one
        # version of it, not a second for a strided table
        self.resistance = np.array([self.co.c_t_lin[:3], self.co.c_n_lin[:3], self.co.lambda2[:3]])
        self.link_table = np.ascontiguousarray(self.table[:, 3:6])
        self.dynamics(np.zeros(5), np.zeros(5))  # compile (start-up, not run time)

    # -- the equations -------------------------------------------------------------------------------
    def dynamics(self, q: np.ndarray, qd: np.ndarray):
        """Mass matrix M (5x5, bodies plus added mass), velocity-product term h and fluid load Q (5,)."""
        return planar_terms(
            q, qd, self.half, self.body, self.offset, self.inertia, self.table, self.loaded, self.current, self.form
        )

    def body_acceleration(self, q, qd, alpha_ddot):
        """g_ddot of the central link with the joints prescribed."""
        mass, bias, load = self.dynamics(q, qd)
        return np.linalg.solve(mass[:3, :3], load[:3] - bias[:3] - mass[:3, 3:] @ alpha_ddot)

    def kinetic_energy(self, q, qd) -> float:
        """Kinetic energy of the bodies plus the fluid's added mass, J."""
        mass, _, _ = self.dynamics(q, qd)
        return 0.5 * qd @ mass @ qd

    def stokes_velocity(self, q, alpha_dot):
        """g_dot of the low-Reynolds kinematic model (net fluid force and torque zero, RFT drag only):
        the resistance matrix K = sum J^T R J gives K_gg g_dot = -K_galpha alpha_dot + K_gg (V, 0)."""
        k, _, _ = planar_terms(
            q,
            np.zeros(5),
            self.half,
            self.body[3:6],
            self.offset[3:6],
            self.resistance,
            self.link_table,
            self.loaded[:3] & False,
            self.current,
            0,
        )
        drift = np.append(self.current, 0.0)
        return drift + np.linalg.solve(k[:3, :3], -k[:3, 3:] @ alpha_dot)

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
                stop.check()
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
        out = np.empty((len(t_grid), len(state)))
        for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
            if regime == "inertial":
                state = self._corner_impulse(gait, a, state, alpha_dot_before if i == 0 else None)
            last = i == len(edges) - 2
            mask = (t_grid >= a) & ((t_grid <= b) if last else (t_grid < b))
            sol = solve_ivp(
                self._rhs_stokes if regime == "stokes" else self._rhs_inertial,
                (a, b),
                state,
                method="RK45",
                dense_output=True,
                rtol=p.sim.rtol,
                atol=p.sim.atol,
                args=(gait,),
            )
            if sol.status != 0 or not np.all(np.isfinite(sol.y)):
                raise SimulationDiverged(f"analytic model failed: {sol.message}", float(a), state)
            out[mask] = sol.sol(t_grid[mask]).T
            state = sol.y[:, -1]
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

    def _rhs_inertial(self, t, state, gait):
        alpha, alpha_dot, alpha_ddot = gait(t)
        q = np.concatenate((state[:3], alpha))
        qd = np.concatenate((state[3:], alpha_dot))
        return np.concatenate((state[3:], self.body_acceleration(q, qd, alpha_ddot)))

    def _rhs_stokes(self, t, state, gait):
        alpha, alpha_dot, _ = gait(t)
        return self.stokes_velocity(np.concatenate([state, alpha]), alpha_dot)
