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


def current_a(voltage_v: float, joint_speed_rad_s: float, m: Motor, scale: float = 1.0) -> float:
    """Armature current of the algebraic (no-inductance) motor model, A."""
    k, r = motor_constants(m)
    return (voltage_v - k * scale * m.gear_ratio * joint_speed_rad_s) / r


def transfer_function(m: Motor, load_inertia_kgm2: float, scale: float = 1.0) -> tuple[float, float]:
    """(K, tau) of alpha(s)/V(s) = K / (s (tau s + 1)) for a pure inertial load at the output:
    K = 1 / (G k), tau = J_total R / (G k)^2 with J_total = load + G^2 J_rotor."""
    k, r = motor_constants(m)
    kg = m.gear_ratio * k * scale
    j = load_inertia_kgm2 + m.gear_ratio ** 2 * m.rotor_inertia_kgm2
    return 1.0 / kg, j * r / kg ** 2


