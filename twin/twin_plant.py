"""The MuJoCo twin as a plant: the stepping loop, the motors' PD at the microcontroller's rate, recording."""

from __future__ import annotations

import time

import mujoco
import numpy as np

from twin import config, hydro
from twin.errors import SimulationDiverged
from twin.mjcf import compile_model
from twin.params import Params
from twin.plant import whole_periods
from twin.sensors import Encoder, joint_zeros
from twin.trajectory import Trajectory
from controllers.pd import JointPD

JOINTS = ("rear", "front")  # alpha1, alpha2



class TwinPlant:
    """MuJoCo model of the prototype with its hydrodynamics, dcmotors, encoders and joint PD loops."""

    def __init__(self, params: Params):
        self.params = params
        self.model = compile_model(params)
        self.data = mujoco.MjData(self.model)
        self.hook = hydro.configure(self.model, params)
        if self.hook is not None:
            self.hook.bind(self.data)
        self.control_period_s = 1.0 / params.pd.rate_hz
        self.steps_per_control = config.steps_per_control(params)
        self.qpos_adr = np.array([self.model.joint(f"{j}_joint").qposadr[0] for j in JOINTS])
        self.act = np.array([self.model.actuator(f"{j}_joint").id for j in JOINTS])
        self.gear = self.model.actuator_gear[self.act, 0]
        self.motorconst = self.model.actuator_gainprm[self.act, 1]
        self.encoder = Encoder(params)
        self.zero = joint_zeros(params)
        self.pd = JointPD(params.pd, params.motor.voltage_v, self.control_period_s)
        self.reference = None
        self.voltage_override: np.ndarray | None = None
        self.reset()

    # -- plant interface ----------------------------------------------------------------------------
    def reset(self, pose=(0.0, 0.0, 0.0), shape=(0.0, 0.0), velocity=(0.0, 0.0, 0.0)) -> None:
        """Place the swimmer at rest (or moving with ``velocity``) with the encoders reading ``shape``; clear
        the record."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:3] = pose
        self.data.qvel[:3] = velocity
        self.data.qpos[self.qpos_adr] = np.asarray(shape, dtype=float) + self.zero
        mujoco.mj_forward(self.model, self.data)
        self.pd.reset(self.encoder.read(self.joint_angles()))
        self.time_offset = 0.0
        self._log: dict[str, list] = {k: [] for k in ("t", "pose", "velocity", "alpha", "alpha_ref", "voltage",
                                                    "current")}
        self._record(self.joint_angles())

    def set_reference(self, reference, t0: float | None = None) -> None:
        """Joint references: a callable of time since ``t0`` (default: now) giving alpha, alpha_dot, ..."""
        self.reference = reference
        self.voltage_override = None
        self.time_offset = self.data.time if t0 is None else t0

    def set_voltage(self, voltage) -> None:
        """Drive the motors open loop with constant voltages (V), bypassing the PD."""
        self.voltage_override = np.clip(np.asarray(voltage, dtype=float), -self.params.motor.voltage_v,
                                        self.params.motor.voltage_v)

    def advance(self, duration_s: float, record_every: int | None = None) -> None:
        """Advance by a whole number of control periods; records a sample every ``record_every`` periods."""
        n = whole_periods(duration_s, self.control_period_s)
        every = record_every or max(1, round(self.params.pd.rate_hz / self.params.sim.sample_rate_hz))
        for k in range(n):
            self._control_period()
            if (k + 1) % every == 0:
                self._record()

    def time_s(self) -> float:
        return float(self.data.time)

    def pose(self) -> np.ndarray:
        """Central link (x, y, theta), world frame."""
        return self.data.qpos[:3].copy()

    def joint_angles(self) -> np.ndarray:
        """True joint angles (alpha1, alpha2), rad."""
        return self.data.qpos[self.qpos_adr].copy()

    def trajectory(self, cycle_period_s: float = 0.0, cycles: int = 0, wall_time_s: float = 0.0) -> Trajectory:
        """Everything recorded since the last reset (also after a divergence)."""
        log = {k: np.array(v) for k, v in self._log.items()}
        return Trajectory(t=log["t"], pose=log["pose"], velocity=log["velocity"], alpha=log["alpha"],
                          alpha_ref=log["alpha_ref"], cycle_period_s=cycle_period_s, cycles=cycles,
                          wall_time_s=wall_time_s, extra={"voltage": log["voltage"], "current": log["current"]})

    # -- gait runs ----------------------------------------------------------------------------------
    def run_gait(self, gait, cycles: int) -> Trajectory:
        """Whole cycles of a gait from rest in its start shape, the PD tracking it; with statistics."""
        self.reset(shape=gait.start)
        self.set_reference(gait)
        gait(0.0)  # compile the gait before the clock starts
        start = time.perf_counter()
        self.advance(cycles * gait.period_s)
        traj = self.trajectory(gait.period_s, cycles, time.perf_counter() - start)
        traj.extra["statistics"] = run_statistics(traj, self.params.motor.voltage_v)
        return traj

    # -- internals ----------------------------------------------------------------------------------
    def _control_period(self) -> None:
        d = self.data
        if self.voltage_override is not None:
            voltage = self.voltage_override
        else:
            ref = self.reference(np.array(d.time - self.time_offset))[0] if self.reference else self.pd.hold
            voltage = self.pd.update(ref, self.encoder.read(d.qpos[self.qpos_adr]))
        d.ctrl[self.act] = voltage
        t_start = d.time
        step = mujoco.mj_step if self.hook is None else self.hook.step
        for _ in range(self.steps_per_control):
            step(self.model, d)
        # MuJoCo resets the state (time back to 0) on a bad position, velocity or acceleration
        if d.time < t_start + 0.5 * self.control_period_s or not np.isfinite(d.qacc).all():
            state = {"qpos": d.qpos.copy(), "qvel": d.qvel.copy()}
            raise SimulationDiverged("twin diverged (non-finite or huge position, velocity or acceleration)",
                                     t_start + self.control_period_s, state)

    def _record(self, reference=None) -> None:
        d = self.data
        log = self._log
        log["t"].append(d.time)
        log["pose"].append(d.qpos[:3].copy())
        log["velocity"].append(d.qvel[:3].copy())
        log["alpha"].append(self.joint_angles())
        if reference is None:  # the reference at the sample's own time (not the last PD update's), true angles
            reference = (self.reference(np.array(d.time - self.time_offset))[0] + self.zero
                         if self.reference is not None and self.voltage_override is None else self.joint_angles())
        log["alpha_ref"].append(np.asarray(reference, dtype=float))
        voltage = d.ctrl[self.act].copy()
        log["voltage"].append(voltage)
        log["current"].append(d.actuator_force[self.act] / (self.gear * self.motorconst))


def run_statistics(traj: Trajectory, v_max: float) -> dict:
    """Joint tracking error and motor voltage and current statistics of a run."""
    err = traj.alpha - traj.alpha_ref
    v, i = traj.extra["voltage"], traj.extra["current"]
    return {"joint_tracking": {"rms_error_rad": np.sqrt(np.mean(err ** 2, axis=0)).tolist(),
                               "max_abs_error_rad": np.max(np.abs(err), axis=0).tolist()},
            "motors": {"joints": list(JOINTS),
                       "rms_voltage_v": np.sqrt(np.mean(v ** 2, axis=0)).tolist(),
                       "max_abs_voltage_v": np.max(np.abs(v), axis=0).tolist(),
                       "rms_current_a": np.sqrt(np.mean(i ** 2, axis=0)).tolist(),
                       "max_abs_current_a": np.max(np.abs(i), axis=0).tolist(),
                       "saturated_fraction": np.mean(np.abs(v) >= 0.999 * v_max, axis=0).tolist()}}
