"""The twin's control periods compiled whole: per period the encoders, the firmware PD, the motor voltages,
the physics steps (with the added mass, or MuJoCo's alone) and a record sample, in one numba loop that
releases the GIL; the same operations in the same order as TwinPlant's Python loop, so the same trajectory
to the last bit (a test). Where MuJoCo's C functions cannot be called from numba (twin.mujoco_c.probe), a
plant asking for it runs the Python loop instead: :func:`loop_to_run`."""

from __future__ import annotations

import numpy as np
from numba import njit

from twin import mujoco_c
from twin.firmware import _pd_law
from twin.hydro import _steps as added_mass_steps
from twin.mujoco_c import steps as mujoco_steps
from twin.sensors import _quantise


def loop_to_run(requested: str) -> str:
    """The loop a plant runs for ``sim.loop = requested``: ``compiled`` only where :func:`mujoco_c.available`
    (else ``python``, the same trajectory; the probe has warned once on stderr). ``python`` never probes."""
    return "compiled" if requested == "compiled" and mujoco_c.available() else "python"


@njit(nogil=True, cache=True)
def _command(qpos, ctrl, ref, first, pd_state, constants):
    """The encoders' readings (twin.sensors), the PD's voltages into data.ctrl."""
    qpos_adr, act, zero, resolution, kp, kd, tf, h, v_max = constants
    last_error, d_state = pd_state
    angles = np.empty(2)
    for j in range(2):
        angles[j] = qpos[qpos_adr[j]]
    error = ref - _quantise(angles, zero, resolution)
    if first:
        last_error[:] = error
    voltage = _pd_law(error, last_error, d_state, kp, kd, tf, h, v_max)
    for j in range(2):
        ctrl[act[j]] = voltage[j]


@njit(nogil=True, cache=True)
def _record(row, t, next_ref, following, views, record, record_constants):
    """One record sample (the layout of TwinPlant._record_into) into row ``row`` of the record arrays."""
    qpos, qvel, ctrl, force = views
    rt, rpose, rvel, ralpha, rref, rvolt, rcur = record
    pose_qpos, pose_dof, qpos_adr, act, zero, motorconst = record_constants
    rt[row, 0] = t
    for i in range(3):
        rpose[row, i] = qpos[pose_qpos[i]]
        rvel[row, i] = qvel[pose_dof[i]]
    for j in range(2):
        alpha = qpos[qpos_adr[j]]
        ralpha[row, j] = alpha
        rref[row, j] = next_ref[j] + zero[j] if following else alpha
        rvolt[row, j] = ctrl[act[j]]
        rcur[row, j] = force[act[j]] / motorconst[j]


@njit(nogil=True, cache=True)
def _diverged(warnings, watched) -> bool:
    total = 0
    for w in watched:
        total += warnings[w]
    return total > 0


@njit(nogil=True, cache=True)
def _after_physics(k, k0, every, row, refs, times, following, state, record, recorded):
    """After period k's physics steps: -1 if MuJoCo warned of a divergence, else the record rows filled."""
    views, _, warnings, watched = state
    if _diverged(warnings, watched):
        return -1
    if (k0 + k + 1) % every == 0:
        _record(row, times[k], refs[k + 1], following, views, record, recorded)
        return row + 1
    return row


# Two loops that differ in their physics call only: numba caches a function by its argument types, and a
# compiled function passed as an argument is a type of its own in every process (it would compile anew).
@njit(nogil=True, cache=True)
def periods_native(
    model_ptr, data_ptr, n_steps, refs, times, first, following, k0, every, row, state, command, record, recorded
):
    """``len(times)`` control periods on MuJoCo's own fluid; the periods done (fewer if MuJoCo warned of
    a divergence) and the record rows filled. ``refs[k]`` is period k's reference and ``refs[k + 1]`` the
    next; ``times[k]`` is the time after period k; ``state`` holds data's views, the PD's state and
    MuJoCo's warning counters."""
    views, pd_state, _, _ = state
    for k in range(times.shape[0]):
        _command(views[0], views[2], refs[k], first and k == 0, pd_state, command)
        mujoco_steps(model_ptr, data_ptr, n_steps)
        filled = _after_physics(k, k0, every, row, refs, times, following, state, record, recorded)
        if filled < 0:
            return k, row
        row = filled
    return times.shape[0], row


@njit(nogil=True, cache=True)
def periods_hooked(
    model_ptr,
    data_ptr,
    n_steps,
    hook_views,
    hook_constants,
    refs,
    times,
    first,
    following,
    k0,
    every,
    row,
    state,
    command,
    record,
    recorded,
):
    """As :func:`periods_native`, with the added mass inside the mass matrix at every physics step."""
    views, pd_state, _, _ = state
    for k in range(times.shape[0]):
        _command(views[0], views[2], refs[k], first and k == 0, pd_state, command)
        added_mass_steps(model_ptr, data_ptr, n_steps, hook_views, hook_constants)
        filled = _after_physics(k, k0, every, row, refs, times, following, state, record, recorded)
        if filled < 0:
            return k, row
        row = filled
    return times.shape[0], row
