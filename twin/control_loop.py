"""The twin's control periods compiled whole: per period the encoders, the firmware PD, the motor voltages,
the physics steps (with the added mass, or MuJoCo's alone), the motors' energy and a record sample, in one
numba loop that releases the GIL; the same operations in the same order as TwinPlant's Python loop, so the
same trajectory to the last bit (a test). Where MuJoCo's C functions cannot be called from numba
(twin.mujoco_c.probe), a plant asking for it runs the Python loop instead: :func:`loop_to_run`."""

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
    """The encoders' readings (twin.sensors), the PD's voltages into data.ctrl; or, with open-loop voltages
    (the last constant, (2,) V, empty when the PD drives: TwinPlant.set_voltage), those, the PD bypassed."""
    qpos_adr, act, zero, resolution, kp, kd, tf, h, v_max, open_loop = constants
    if open_loop.shape[0] > 0:
        for j in range(2):
            ctrl[act[j]] = open_loop[j]
        return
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


# the small kernels are inlined into the compiled loops (numba's own inlining): a call per period costs more
@njit(nogil=True, cache=True, inline="always")
def _positive_part(p0, p1, dt):
    """The integral over ``dt`` of max(p, 0), p linear from ``p0`` to ``p1`` (exact for that line)."""
    if p0 >= 0.0 and p1 >= 0.0:
        return 0.5 * dt * (p0 + p1)
    if p0 <= 0.0 and p1 <= 0.0:
        return 0.0
    top = max(p0, p1)
    return 0.5 * dt * top * top / (abs(p0) + abs(p1))  # the triangle above zero


@njit(nogil=True, cache=True, inline="always")
def accumulate_energy(energy, omega, ctrl, qvel, where, motor, period):
    """Add one control period's energy of each motor to ``energy`` (4,): the electrical energy drawn (J, rear
    then front) and the joint's positive mechanical work (J, rear then front). ``omega`` (2,) holds the
    joints' speeds at the period's start and is left holding those at its end (``qvel``'s), the next
    period's start; ``where`` (2, 2) the actuators and the joints' dofs, ``motor`` (5, 2) each dcmotor's
    resistance R, motor constant K, gear G and control range (lower, upper); ``period`` the period, s. The
    same kernel for both loops.

    The dcmotor has no inductance (no actuator state), so its current is algebraic, i = (V - K G w) / R,
    with R = ``actuator_gainprm[0]``, K = ``actuator_gainprm[1]`` and G = ``actuator_gear[0]`` (MuJoCo's
    force is K i, its joint torque G K i). The voltage V is held over the period (the PD's zero-order hold),
    so the electrical power V i and the mechanical power G K i w are functions of the joint speed w alone;
    each is integrated over the period by the trapezoid rule on w at its start and end, counting only
    the power's positive part (of the line between the two ends): a motor does not give back the energy it
    regenerates (an H-bridge without regeneration), nor the work the water does on a joint. The rule's
    error is that of the line through the period's two ends: against the trapezoid over every physics step
    (at a 0.1 ms step) below 2e-3 of a cycle's electrical energy and of its positive work on the square,
    circle and bisquare gaits (periods 1 s and 4 s, pd.rate_hz = 200), and it does not shrink with the
    step. The physics' own error is larger: at the default step 0.4 to 1 % of the energy per cycle against
    a five times finer step, first order in it (tests/test_energy.py)."""
    for j in range(2):
        resistance, motorconst, gear = motor[0, j], motor[1, j], motor[2, j]
        v = min(max(ctrl[where[0, j]], motor[3, j]), motor[4, j])  # MuJoCo's clamp of a limited control
        w0, w1 = omega[j], qvel[where[1, j]]
        i0 = (v - motorconst * gear * w0) / resistance
        i1 = (v - motorconst * gear * w1) / resistance
        energy[j] += _positive_part(v * i0, v * i1, period)
        torque = gear * motorconst  # joint torque per ampere
        energy[2 + j] += _positive_part(torque * i0 * w0, torque * i1 * w1, period)
        omega[j] = w1


@njit(nogil=True, cache=True)
def _record(row, t, next_ref, following, views, energy, record, record_constants):
    """One record sample (the layout of TwinPlant._record_into) into row ``row`` of the record arrays."""
    qpos, qvel, ctrl, force = views
    rt, rpose, rvel, ralpha, rref, rvolt, rcur, renergy = record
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
    for k in range(4):
        renergy[row, k] = energy[k]


@njit(nogil=True, cache=True)
def _diverged(warnings, watched) -> bool:
    total = 0
    for w in watched:
        total += warnings[w]
    return total > 0


@njit(nogil=True, cache=True)
def _after_physics(k, k0, every, row, refs, times, following, state, record, recorded, metered):
    """After period k's physics steps: -1 if MuJoCo warned of a divergence, else the period's energy added
    and the record rows filled."""
    views, _, (energy, omega), warnings, watched = state
    if _diverged(warnings, watched):
        return -1
    where, motor, period = metered
    accumulate_energy(energy, omega, views[2], views[1], where, motor, period)
    if (k0 + k + 1) % every == 0:
        _record(row, times[k], refs[k + 1], following, views, energy, record, recorded)
        return row + 1
    return row


# Two loops that differ in their physics call only: numba caches a function by its argument types, and a
# compiled function passed as an argument is a type of its own in every process (it would compile anew).
@njit(nogil=True, cache=True)
def periods_native(
    model_ptr,
    data_ptr,
    n_steps,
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
    metered,
):
    """``len(times)`` control periods on MuJoCo's own fluid; the periods done (fewer if MuJoCo warned of
    a divergence) and the record rows filled. ``refs[k]`` is period k's reference and ``refs[k + 1]`` the
    next; ``times[k]`` is the time after period k; ``state`` holds data's views, the PD's state, the
    energy's state (the motors' energies so far, the joints' speeds at the coming period's start) and
    MuJoCo's warning counters; ``metered`` the constants of :func:`accumulate_energy` (where, motor, period)."""
    views, pd_state, _, _, _ = state
    for k in range(times.shape[0]):
        _command(views[0], views[2], refs[k], first and k == 0, pd_state, command)
        mujoco_steps(model_ptr, data_ptr, n_steps)
        filled = _after_physics(k, k0, every, row, refs, times, following, state, record, recorded, metered)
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
    metered,
):
    """As :func:`periods_native`, with the added mass inside the mass matrix at every physics step."""
    views, pd_state, _, _, _ = state
    for k in range(times.shape[0]):
        _command(views[0], views[2], refs[k], first and k == 0, pd_state, command)
        added_mass_steps(model_ptr, data_ptr, n_steps, hook_views, hook_constants)
        filled = _after_physics(k, k0, every, row, refs, times, following, state, record, recorded, metered)
        if filled < 0:
            return k, row
        row = filled
    return times.shape[0], row
