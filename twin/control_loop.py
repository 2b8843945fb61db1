"""The twin's control periods compiled whole: per period the encoders, the firmware PD, the motor voltages,
the physics steps (with the added mass, or MuJoCo's alone) and a record sample, in one numba loop that
releases the GIL; the same operations in the same order as TwinPlant's Python loop, so the same trajectory
to the last bit (a test)."""

from __future__ import annotations

import numpy as np
from numba import njit

from twin.firmware import _pd_law


@njit(nogil=True, cache=True)
def _command(qpos, ctrl, ref, first, pd_state, constants):
    """Encoders (quantised angles less the zeros), the PD's voltages into data.ctrl."""
    qpos_adr, act, zero, resolution, kp, kd, tf, h, v_max = constants
    last_error, d_state = pd_state
    error = np.empty(2)
    for j in range(2):
        error[j] = ref[j] - np.rint((qpos[qpos_adr[j]] - zero[j]) / resolution) * resolution
        if first:
            last_error[j] = error[j]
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


@njit(nogil=True)
def periods(physics, physics_args, refs, times, first, following, k0, every, row0, state, command, record, recorded):
    """``len(times)`` control periods; the periods done (fewer if MuJoCo warned of a divergence) and the
    record rows filled. ``physics(*physics_args)`` runs a period's physics steps (with the added mass, or
    MuJoCo's alone). ``refs[k]`` is period k's reference and ``refs[k + 1]`` the next; ``times[k]`` is the
    time after period k; ``state`` holds data's views, the PD's state and MuJoCo's warning counters."""
    views, pd_state, warnings, watched = state
    row = row0
    for k in range(times.shape[0]):
        _command(views[0], views[2], refs[k], first and k == 0, pd_state, command)
        physics(*physics_args)
        if _diverged(warnings, watched):
            return k, row
        if (k0 + k + 1) % every == 0:
            _record(row, times[k], refs[k + 1], following, views, record, recorded)
            row += 1
    return times.shape[0], row
