"""The gearmotor's electrical constants from its datasheet operating points (motor side of the gearbox)."""

from __future__ import annotations

from twin.params import Motor


def motor_constants(m: Motor) -> tuple[float, float]:
    """Motor constant K (V s/rad = N m/A) and terminal resistance R (Ohm) of the linear DC-motor model
    whose torque-speed line at the rated voltage passes through the datasheet's no-load speed and stall
    torque: K = V / (G w_nl), R = K V / (tau_stall / G). This is MuJoCo's own ``dcmotor nominal`` rule;
    the gearbox's losses are lumped into R (so the modelled stall current is lower than the datasheet's)."""
    k = m.voltage_v / (m.no_load_speed_rad_s * m.gear_ratio)
    return k, k * m.voltage_v / (m.stall_torque_nm / m.gear_ratio)
