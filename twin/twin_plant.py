"""The MuJoCo twin as a plant: the stepping loop, the motors' PD at the microcontroller's rate, recording."""

from __future__ import annotations

import time
from typing import TypedDict

import mujoco
import numpy as np

from twin import control_loop, hydro, mujoco_c
from twin.errors import ConfigError, SimulationDiverged, stop_status
from twin.firmware import JointPD
from twin.joint_motion import JointReference
from twin.mjcf import JOINTS, Addresses, compile_model, medium
from twin.params import Robot, steps_per_control, whole_periods
from twin.sensors import Encoder, joint_zeros
from twin.stop import StopToken
from twin.trajectory import Trajectory

INSTABILITY_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)
RECORD_WIDTHS = {
    "t": 1,
    "pose": 3,
    "velocity": 3,
    "alpha": 2,
    "alpha_ref": 2,
    "voltage": 2,
    "current": 2,
    "energy": 4,  # since the reset, J: electrical drawn rear, front; positive mechanical work rear, front
}
CLOSED_LOOP = np.empty(0)  # no open-loop voltages: the compiled loop's PD drives the motors
COMPILED_BATCH = 100  # control periods per compiled call (0.5 s at 200 Hz): a stop is seen within one batch
RECORD_ROWS = 256  # the record's first room, in samples; it doubles whenever an advance needs more


def check_regime(params: Robot) -> None:
    """The twin is MuJoCo's inertial model: a parameter set in another regime is refused, not ignored."""
    if params.sim.regime != "inertial":
        raise ConfigError(
            f"sim.regime = {params.sim.regime}: the analytic model's kinematic limit; the twin (MuJoCo) is "
            "always inertial: use the analytic plant, or sim.regime = inertial"
        )


class TwinPlant:
    """MuJoCo model of the prototype with its hydrodynamics, dcmotors, encoders and joint PD loops."""

    def __init__(self, params: Robot, stop: StopToken | None = None):
        """``stop``: the token whose request stops a run between control periods (a fresh one: never)."""
        check_regime(params)
        self.params, self.stop = params, stop or StopToken()
        self.model = compile_model(params)
        self.data = mujoco.MjData(self.model)
        self._watched = np.array([int(w) for w in INSTABILITY_WARNINGS])  # indices into data.warning.number
        self.hook = hydro.configure(self.model, params)
        if self.hook is not None:
            self.hook.bind(self.data)
        self.control_period_s = params.pd.period_s
        self.steps_per_control = steps_per_control(params)
        where = Addresses(self.model)
        self.pose_qpos, self.pose_dof, self.qpos_adr, self.act = (
            where.pose_qpos,
            where.pose_dof,
            where.joint_qpos,
            where.actuators,
        )
        self.joint_dof = where.dof[3:]
        self.motorconst = self.model.actuator_gainprm[self.act, 1]
        self._metered = self._motor_constants()
        self._energy = np.zeros(4)  # the motors' energies since the reset (twin.control_loop.accumulate_energy)
        self._omega = np.zeros(2)  # the joints' speeds at the coming period's start (the energy's state)
        self.encoder = Encoder(params)
        self.zero = joint_zeros(params)
        self.pd = JointPD(params.pd, params.motor.voltage_v, self.control_period_s)
        self._bind_compiled_loop()
        self.reference: JointReference | None = None
        self.voltage_override: np.ndarray | None = None
        self._record: dict[str, np.ndarray] = {}  # the record since the reset: its first self._rows rows
        self._rows = 0
        self._allocate_record(RECORD_ROWS)
        self.reset()

    # -- plant interface ----------------------------------------------------------------------------
    def reset(self, pose=(0.0, 0.0, 0.0), shape=(0.0, 0.0), velocity=(0.0, 0.0, 0.0)) -> None:
        """Place the swimmer at rest (or moving with ``velocity``) with the encoders reading ``shape``; clear
        the record and the reference (the PD holds the shape)."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.pose_qpos] = pose
        self.data.qvel[self.pose_dof] = velocity
        self.data.qpos[self.qpos_adr] = np.asarray(shape, dtype=float) + self.zero
        mujoco.mj_forward(self.model, self.data)
        self.pd.reset(self.encoder.read(self.joint_angles()))
        self.reference, self.voltage_override, self.time_offset = None, None, 0.0
        self._energy[:] = 0.0
        self._omega[:] = self.data.qvel[self.joint_dof]
        self._ref = self.pd.hold  # the reference (encoder frame) for the coming period
        self._record_into(0)
        self._rows = 1

    def write_water(self, params: Robot) -> None:
        """The water of ``params`` written into this plant in place, no model compiled: MuJoCo's medium
        (twin.mjcf.medium: density, viscosity, the current as its wind) and the hook's coefficients and
        current (AddedMassHook.write_water); ``params`` becomes the plant's. Only the hydrodynamic
        coefficients and the water may differ from the plant's parameters (the caller checks it): whatever
        else the compiled model or the firmware holds stays as it was built."""
        check_regime(params)
        o = self.model.opt
        o.density, o.viscosity, o.wind[:] = medium(params)
        if self.hook is not None:
            self.hook.write_water(self.model, params)
        self.params = params

    def set_reference(self, reference: JointReference, t0: float | None = None) -> None:
        """Joint references: a callable of time since ``t0`` (default: now) giving alpha, alpha_dot, ..."""
        self.reference = reference
        self.voltage_override = None
        self.time_offset = self.data.time if t0 is None else t0
        self._ref = self.reference(np.array(self.data.time - self.time_offset))[0]

    def set_voltage(self, voltage) -> None:
        """Drive the motors open loop with constant voltages (V), bypassing the PD."""
        v_max = self.params.motor.voltage_v
        self.voltage_override = np.asarray(voltage, dtype=float).clip(-v_max, v_max)

    def advance(self, duration_s: float, record_every: int | None = None) -> None:
        """Advance by a whole number of control periods; records a sample every ``record_every`` periods
        into the record (its room made for them all first, doubled where it would not hold them; kept, up to the
        last sample, if the run diverges or is interrupted).
        With ``sim.loop = compiled`` (where it can run: :attr:`loop`) the periods run in compiled batches
        (twin.control_loop), checking for a stop between batches, open-loop voltages included; with
        ``python``, one period at a time."""
        n = whole_periods(duration_s, self.control_period_s)
        every = record_every or max(1, round(self.params.pd.rate_hz / self.params.sim.sample_rate_hz))
        if self._rows + n // every > len(self._record["t"]):
            self._allocate_record(2 * (self._rows + n // every))
        filled = self._rows
        try:
            if self.loop == "compiled":
                for k0 in range(0, n, COMPILED_BATCH):
                    self.stop.check()
                    filled = self._compiled_periods(k0, min(COMPILED_BATCH, n - k0), every, filled)
            else:
                for k in range(n):
                    self.stop.check()
                    self._control_period()
                    if (k + 1) % every == 0:
                        self._record_into(filled)
                        filled += 1
        finally:
            self._rows = filled

    def time_s(self) -> float:
        return float(self.data.time)

    def pose(self) -> np.ndarray:
        """Central link (x, y, theta), world frame."""
        return self.data.qpos.take(self.pose_qpos)  # a copy

    def joint_angles(self) -> np.ndarray:
        """True joint angles (alpha1, alpha2), rad."""
        return self.data.qpos.take(self.qpos_adr)

    def trajectory(self, cycle_period_s: float = 0.0, cycles: int = 0, wall_time_s: float = 0.0) -> Trajectory:
        """Everything recorded since the last reset (also after a divergence); besides the motors' voltage and
        current, ``extra`` holds each motor's electrical energy drawn and its joint's positive mechanical
        work since the reset, J, rear then front (``electrical_energy_j``, ``positive_work_j``: cumulative,
        added up every control period whatever the sample rate; twin.control_loop.accumulate_energy)."""
        log = {key: values[: self._rows].copy() for key, values in self._record.items()}
        return Trajectory(
            t=log["t"][:, 0],
            pose=log["pose"],
            velocity=log["velocity"],
            alpha=log["alpha"],
            alpha_ref=log["alpha_ref"],
            cycle_period_s=cycle_period_s,
            cycles=cycles,
            wall_time_s=wall_time_s,
            extra={
                "voltage": log["voltage"],
                "current": log["current"],
                "electrical_energy_j": log["energy"][:, :2],
                "positive_work_j": log["energy"][:, 2:],
            },
        )

    def energies_j(self) -> np.ndarray:
        """The motors' energies since the reset, J (4,): the electrical energy drawn, rear then front, and the
        joints' positive mechanical work, rear then front (the record's ``energy``, as it stands now)."""
        return self._energy.copy()

    def encoder_readings(self) -> np.ndarray:
        """What the encoders read at every recorded sample since the last reset (n, 2) rad: the robot's own
        log, the joints as its controller sees them (quantised, from the encoders' zero)."""
        return self.encoder.read(self.trajectory().alpha)

    # -- gait runs ----------------------------------------------------------------------------------
    def run_gait(
        self, gait, cycles: int, on_cycle=None, keep_partial: bool = False, record_every: int | None = None
    ) -> Trajectory:
        """Whole cycles of a gait from rest in its start shape, the PD tracking it; with statistics.
        ``on_cycle(k)`` is called after each cycle. With ``keep_partial``, Ctrl-C or a divergence stops
        the run (``extra["status"]`` says why) with the record up to then, instead of raising.
        ``record_every``: as in :meth:`advance`."""
        self.reset(shape=gait.start)
        self.set_reference(gait)
        start = time.perf_counter()
        done, status = 0, "completed"
        try:
            for done in range(1, cycles + 1):
                self.advance(gait.period_s, record_every)
                if on_cycle is not None:
                    on_cycle(done)
        except (KeyboardInterrupt, SimulationDiverged) as exc:
            if not keep_partial:
                raise
            done -= 1
            status = stop_status(exc)
        traj = self.trajectory(gait.period_s, done, time.perf_counter() - start).until(done * gait.period_s)
        traj.extra["statistics"] = run_statistics(traj, self.params.motor.voltage_v)
        traj.extra["status"] = status
        return traj

    # -- internals ----------------------------------------------------------------------------------
    def _motor_constants(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The constants of twin.control_loop.accumulate_energy, the model's own numbers by address: the
        actuators and the joints' dofs; each dcmotor's resistance and motor constant (its gain parameters),
        gear and control range; the control period (the physics steps it takes)."""
        m, act = self.model, self.act
        limited = m.actuator_ctrllimited[act].astype(bool)
        where = np.array([act, self.joint_dof], dtype=np.int64)
        motor = np.array(
            [
                m.actuator_gainprm[act, 0],
                m.actuator_gainprm[act, 1],
                m.actuator_gear[act, 0],
                np.where(limited, m.actuator_ctrlrange[act, 0], -np.inf),
                np.where(limited, m.actuator_ctrlrange[act, 1], np.inf),
            ]
        )
        return where, motor, float(self.steps_per_control * m.opt.timestep)

    def _bind_compiled_loop(self) -> None:
        """The loop this plant runs, :attr:`loop`: ``sim.loop``, but ``python`` where MuJoCo's C functions
        cannot be called from numba (twin.control_loop.loop_to_run: probed once per process, one warning on
        stderr); for ``compiled``, the arguments of twin.control_loop's periods_native or periods_hooked that
        stay for the plant's life (views into data)."""
        self.loop = control_loop.loop_to_run(self.params.sim.loop)
        if self.loop != "compiled":
            return
        m, d, spc = self.model, self.data, self.steps_per_control
        self._pointers = mujoco_c.pointers(m, d)
        self._periods = (
            (control_loop.periods_native, (*self._pointers, spc))
            if self.hook is None
            else (control_loop.periods_hooked, (*self._pointers, spc, *self.hook.compiled_arguments))
        )
        self._loop_views = (d.qpos, d.qvel, d.ctrl, d.actuator_force)
        self._warnings = d.warning.number
        # a batch's physics steps as MuJoCo's clock adds them: the start time (written at every call), then
        # the timestep at every step
        self._clock = np.full(COMPILED_BATCH * spc + 1, m.opt.timestep)
        self._open_loop_state = (False, np.zeros(2), np.zeros(2))  # a PD state for open loop, which never reads it
        pd = self.pd
        self._command_constants = (
            self.qpos_adr,
            self.act,
            self.encoder.zero_rad,
            self.encoder.resolution_rad,
            pd.kp,
            pd.kd,
            pd.tf,
            pd.h,
            pd.v_max,
        )
        self._record_constants = (self.pose_qpos, self.pose_dof, self.qpos_adr, self.act, self.zero, self.motorconst)

    def _compiled_periods(self, k0: int, m: int, every: int, row: int) -> int:
        """Periods k0 .. k0 + m - 1 of an advance in one compiled call; the record rows filled after them.
        The references of all m periods are evaluated at once, at the times MuJoCo will reach (its time
        adds the timestep at every step: the same sums here)."""
        d, spc = self.data, self.steps_per_control
        clock = self._clock[: m * spc + 1]
        clock[0] = d.time
        times = np.add.accumulate(clock)[spc::spc]
        refs = np.empty((m + 1, 2))
        refs[0] = self._ref
        refs[1:] = self._ref if self.reference is None else self.reference(times - self.time_offset)[0]
        open_loop = self.voltage_override is not None
        # open loop, the PD is bypassed and its state left as it is (as the Python loop leaves it)
        first, last_error, d_state = self._open_loop_state if open_loop else self.pd.loop_state()
        t_start = d.time
        periods, pointers = self._periods
        done, row = periods(  # type: ignore[call-arg]  # numba's stubs see a Dispatcher
            *pointers,
            refs,
            times,
            first,
            self.reference is not None and not open_loop,
            k0,
            every,
            row,
            (
                self._loop_views,
                (last_error, d_state),
                (self._energy, self._omega),
                self._warnings,
                self._watched,
            ),
            (*self._command_constants, self.voltage_override if open_loop else CLOSED_LOOP),
            self._record_views,
            self._record_constants,
            self._metered,
        )
        self._ref = refs[done]
        if done < m:
            raise self._divergence(t_start + (done + 1) * self.control_period_s)
        return row

    def _control_period(self) -> None:
        d = self.data
        if self.voltage_override is not None:
            voltage = self.voltage_override
        else:
            voltage = self.pd.update(self._ref, self.encoder.read(d.qpos[self.qpos_adr]))
        d.ctrl[self.act] = voltage
        t_start = d.time
        step = mujoco.mj_step if self.hook is None else self.hook.step
        for _ in range(self.steps_per_control):
            step(self.model, d)
        if self._instability_warnings():  # zero since reset(); MuJoCo has also reset the state
            raise self._divergence(t_start + self.control_period_s)
        control_loop.accumulate_energy(self._energy, self._omega, d.ctrl, d.qvel, *self._metered)
        if self.reference is not None:  # for the next period, and for a sample taken now
            self._ref = self.reference(np.array(d.time - self.time_offset))[0]

    def _divergence(self, time_s: float) -> SimulationDiverged:
        """The error of a run MuJoCo warned about (it has reset the state, which is kept for the report)."""
        return SimulationDiverged(
            "twin diverged (MuJoCo's warning of a non-finite or huge position, velocity or acceleration)",
            time_s,
            {"qpos": self.data.qpos.copy(), "qvel": self.data.qvel.copy()},
        )

    def _instability_warnings(self) -> int:
        """MuJoCo's count of bad positions, velocities and accelerations in this data (its own signal)."""
        return int(self.data.warning.number[self._watched].sum())

    def _allocate_record(self, rows: int) -> None:
        """Room for ``rows`` record samples, the record so far (its first self._rows rows) copied in."""
        record = {key: np.empty((rows, width)) for key, width in RECORD_WIDTHS.items()}
        for key, values in self._record.items():
            record[key][: self._rows] = values[: self._rows]
        self._record = record
        self._record_views = tuple(record[key] for key in RECORD_WIDTHS)  # the compiled loop's record arrays

    def _record_into(self, row: int) -> None:
        d, record = self.data, self._record
        record["t"][row] = d.time
        record["pose"][row] = d.qpos[self.pose_qpos]
        record["velocity"][row] = d.qvel[self.pose_dof]
        alpha = d.qpos[self.qpos_adr]
        record["alpha"][row] = alpha
        following = self.reference is not None and self.voltage_override is None
        record["alpha_ref"][row] = self._ref + self.zero if following else alpha  # true-angle reference
        record["voltage"][row] = d.ctrl[self.act]
        record["current"][row] = d.actuator_force[self.act] / self.motorconst  # motor-side torque / K
        record["energy"][row] = self._energy


class JointTracking(TypedDict):
    """RMS and largest joint error (rad), and each joint's range of motion over the run (its largest less its
    smallest angle, rad) as the joint made it and as the reference asked it; rear then front."""

    rms_error_rad: list[float]
    max_abs_error_rad: list[float]
    swept_rad: list[float]
    asked_rad: list[float]


class MotorStatistics(TypedDict):
    """Each motor's RMS and largest voltage (V) and current (A), and the fraction of time at its supply."""

    joints: list[str]
    rms_voltage_v: list[float]
    max_abs_voltage_v: list[float]
    rms_current_a: list[float]
    max_abs_current_a: list[float]
    saturated_fraction: list[float]


class RunStatistics(TypedDict):
    joint_tracking: JointTracking
    motors: MotorStatistics


def run_statistics(traj: Trajectory, v_max: float) -> RunStatistics:
    """Joint tracking error and motor voltage and current statistics of a run."""
    err = traj.alpha - traj.alpha_ref
    v, i = traj.extra["voltage"], traj.extra["current"]
    return {
        "joint_tracking": {
            "rms_error_rad": np.sqrt(np.mean(err**2, axis=0)).tolist(),
            "max_abs_error_rad": np.max(np.abs(err), axis=0).tolist(),
            "swept_rad": np.ptp(traj.alpha, axis=0).tolist(),
            "asked_rad": np.ptp(traj.alpha_ref, axis=0).tolist(),
        },
        "motors": {
            "joints": list(JOINTS),
            "rms_voltage_v": np.sqrt(np.mean(v**2, axis=0)).tolist(),
            "max_abs_voltage_v": np.max(np.abs(v), axis=0).tolist(),
            "rms_current_a": np.sqrt(np.mean(i**2, axis=0)).tolist(),
            "max_abs_current_a": np.max(np.abs(i), axis=0).tolist(),
            "saturated_fraction": np.mean(np.abs(v) >= 0.999 * v_max, axis=0).tolist(),
        },
    }
