"""The twin's hydrodynamics: MuJoCo's native ellipsoid model, optionally completed, or Morison forces.

``native``: MuJoCo's fluid model alone (it applies no added-mass inertia). ``native_complete``: native
plus Kirchhoff's missing part, with MuJoCo's own virtual masses: -M_A a into the mass matrix and the
rotating-frame term omega (-mu_t u_n, mu_n u_t). ``morison``: MuJoCo's fluid off; the analytic model's
per-element forces (twin.planar, the same code and coefficients) with the added mass in the mass matrix.
Each step: mj_step1 -> add J^T M_A J into data.M (CSR) -> mj_factorM -> loads into qfrc_applied -> mj_step2.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numba import njit

from twin.coefficients import COEFFICIENTS, ELEMENT_BODY, ELEMENTS, element_coefficients
from twin.mjcf import Addresses
from twin.mujoco_c import mj_factorM, mj_step1, mj_step2
from twin.params import Robot
from twin.planar import FORMS, LAMBDA1, MU_N, MU_T, Form, planar_terms

FLUID_GEOMS = ("central_link", "rear_link", "front_link", "float_wetted")


def native_added_mass(model: mujoco.MjModel, density: float) -> np.ndarray:
    """(9, 4) coefficient table holding MuJoCo's virtual masses of the fluid geoms (geom x along the
    element, y across it in the plane, z vertical), zero elsewhere."""
    table = np.zeros((len(COEFFICIENTS), len(ELEMENTS)))
    for e, name in enumerate(FLUID_GEOMS):
        fluid = model.geom_fluid[model.geom(name).id]
        if fluid[0] > 0:
            table[MU_T, e], table[MU_N, e], table[LAMBDA1, e] = (
                density * fluid[6],
                density * fluid[7],
                density * fluid[11],
            )
    return table


class AddedMassHook:
    """The per-step added mass and fluid loads of ``morison`` and ``native_complete``."""

    def __init__(self, model: mujoco.MjModel, params: Robot):
        g = params.geometry
        self.half = np.array([g.central_length_m, g.rear_length_m, g.front_length_m]) / 2
        self.body = ELEMENT_BODY.astype(np.int64)
        self.offset = np.zeros((len(ELEMENTS), 2))
        morison = params.hydro.model == "morison"
        # a plain int: numba dispatches an enum slowly
        self.form = int(FORMS[params.hydro.added_mass_form] if morison else Form.COMPLETION)
        self.table = np.empty((len(COEFFICIENTS), len(ELEMENTS)))
        self.inertia = np.empty((3, len(ELEMENTS)))
        self.current = np.empty(2)
        self.write_water(model, params)
        self.loaded = np.ones(len(ELEMENTS), dtype=bool)
        where = Addresses(model)
        self.q_qpos, self.q_dof = where.qpos, where.dof  # q = (x, y, theta, alpha1, alpha2)
        # CSR lower-triangle entries of data.M, as (row, col) indices of the 5x5 matrix in q order
        dof_to_q = np.argsort(self.q_dof)
        rows = np.repeat(np.arange(model.nv), model.M_rownnz)
        cols = model.M_colind[np.concatenate([np.arange(a, a + n) for a, n in zip(model.M_rowadr, model.M_rownnz)])]
        self.m_rows, self.m_cols = dof_to_q[rows], dof_to_q[cols]

    def write_water(self, model: mujoco.MjModel, params: Robot) -> None:
        """The coefficient table, the added inertias and the current of ``params`` written in place, where
        the compiled steps read them: a new hydrodynamics or current without a new hook or model (the
        model's, the added-mass form and the element layout stay those the hook was made with)."""
        if params.hydro.model == "morison":
            self.table[:] = element_coefficients(params).table
        else:
            self.table[:] = native_added_mass(model, params.fluid.density_kg_m3)
        self.inertia[:] = self.table[[MU_T, MU_N, LAMBDA1]]
        self.current[:] = (params.fluid.current_x_mps, params.fluid.current_y_mps)

    def bind(self, data: mujoco.MjData) -> None:
        """Keep views of the arrays the hook reads and writes (they live as long as ``data``)."""
        self._views = (data.qpos, data.qvel, data.M, data.qfrc_applied)
        self._constants = (
            self.q_qpos,
            self.q_dof,
            self.m_rows,
            self.m_cols,
            self.half,
            self.body,
            self.offset,
            self.inertia,
            self.table,
            self.loaded,
            self.current,
            self.form,
        )
        scratch = tuple(np.zeros_like(a) for a in self._views)  # compile now, at start-up
        _augment(*scratch, *self._constants)  # type: ignore[call-arg]  # numba's stubs see a Dispatcher

    def terms(self, data: mujoco.MjData):
        """Added mass (5x5, q order) and generalised fluid load minus its velocity-product part (5,)."""
        q, qd = data.qpos[self.q_qpos], data.qvel[self.q_dof]
        mass, bias, load = planar_terms(
            q, qd, self.half, self.body, self.offset, self.inertia, self.table, self.loaded, self.current, self.form
        )
        return mass, load - bias

    @property
    def compiled_arguments(self) -> tuple:
        """The arguments of :func:`_steps` after the pointers and the step count."""
        return self._views, self._constants

    def step(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """One physics step with the added mass inside the mass matrix."""
        mujoco.mj_step1(model, data)
        _augment(*self._views, *self._constants)  # type: ignore[call-arg]
        mujoco.mj_factorM(model, data)
        mujoco.mj_step2(model, data)


@njit(cache=True)
def _augment(
    qpos, qvel, csr, qfrc, q_qpos, q_dof, m_rows, m_cols, half, body, offset, inertia, table, loaded, current, form
):
    """In place: data.M += added mass (CSR entries), data.qfrc_applied = fluid load - velocity products."""
    q, qd = np.empty(5), np.empty(5)
    for i in range(5):
        q[i], qd[i] = qpos[q_qpos[i]], qvel[q_dof[i]]
    mass, bias, load = planar_terms(q, qd, half, body, offset, inertia, table, loaded, current, form)
    for k in range(csr.shape[0]):
        csr[k] += mass[m_rows[k], m_cols[k]]
    for i in range(5):
        qfrc[q_dof[i]] = load[i] - bias[i]


@njit(nogil=True, cache=True)
def _steps(model_ptr, data_ptr, n, views, constants):
    """``n`` physics steps with the added mass inside the mass matrix, compiled whole: the same calls as
    :meth:`AddedMassHook.step`, without returning to Python between steps (and without the GIL).
    ``views`` and ``constants`` are the arguments of :func:`_augment`."""
    for _ in range(n):
        mj_step1(model_ptr, data_ptr)
        _augment(*views, *constants)
        mj_factorM(model_ptr, data_ptr)
        mj_step2(model_ptr, data_ptr)


def configure(model: mujoco.MjModel, params: Robot) -> AddedMassHook | None:
    """The per-step hook of the chosen model, or None for ``native`` (the compiled scene already states
    the fluid it uses: ``twin.mjcf.scene_spec``)."""
    if params.hydro.model == "native":
        return None
    return AddedMassHook(model, params)
