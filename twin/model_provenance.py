"""The table of models/README.md that says where every value of the MJCF comes from, its numbers computed from
the parameters (and the parts derived from them), so that no figure there is typed by hand."""

from __future__ import annotations

import dataclasses
import math

from twin.coefficients import float_added_mass
from twin.mass_properties import displaced_mass, float_part, link_part, planar_bodies
from twin.motor import motor_constants
from twin.params import Robot

BLOCK = "values"  # the markers <!-- values:start --> ... <!-- values:end --> in models/README.md
KGMM_PER_NM = 1000 / 9.80665  # a datasheet's kg*mm of torque per N*m


def _row(value: str, unit: str, grade: str, source: str) -> str:
    return f"| {value} | {unit} | {grade} | {source} |"


def values_table(p: Robot) -> str:
    """The Markdown table of every MJCF value with its grade and source, and the float's added mass."""
    g, m, f, h, mat = p.geometry, p.motor, p.float, p.housing, p.materials
    k, r = motor_constants(m)
    link = link_part("link", g.front_length_m, g.link_thickness_m, g.link_height_m, mat.pla_density_kg_m3)
    body = float_part(p)
    lengths = (
        f"{g.front_length_m:.5g} (`geometry.front_length_m`, `geometry.rear_length_m`)"
        if g.front_length_m == g.rear_length_m
        else f"front {g.front_length_m:.5g} (`geometry.front_length_m`), rear {g.rear_length_m:.5g} "
        "(`geometry.rear_length_m`)"
    )
    rpm = m.no_load_speed_rad_s * 60 / (2 * math.pi)
    stall_ohm = m.voltage_v / m.stall_current_a
    ellipsoid = float_added_mass(_with_float_added_mass(p, "ellipsoid"))
    strip = float_added_mass(_with_float_added_mass(p, "strip"))
    rows = [
        "| value | unit | grade | source / derivation |",
        "|---|---|---|---|",
        _row(f"central link length {g.central_length_m:.4g} (`geometry.central_length_m`)", "m", "P", "paper"),
        _row(f"lateral link lengths {lengths}", "m", "P", "paper"),
        _row(
            f"lateral link section {g.link_height_m:.3f} (immersed height, `geometry.link_height_m`) × "
            f"{g.link_thickness_m:.3f} (`geometry.link_thickness_m`)",
            "m",
            "E",
            "the paper's table was lost; a 3-D-printed paddle",
        ),
        _row(
            f"central link section {g.central_height_m:.3f} (`geometry.central_height_m`) × "
            f"{g.central_width_m:.3f} (`geometry.central_width_m`)",
            "m",
            "E",
            "must hold two 10 × 12 mm gearmotors",
        ),
        _row(f"PLA density {mat.pla_density_kg_m3:g} (`materials.pla_density_kg_m3`)", "kg/m³", "D", "PLA datasheets"),
        _row(
            f"lateral link mass {link.mass:.4g}, yaw inertia {link.inertia[2, 2]:.4g}",
            "kg, kg·m²",
            "Dv",
            "trimesh box × PLA density (MuJoCo gets the same from the box geom)",
        ),
        _row(f"gearmotor mass {m.mass_kg:g} each (`motor.mass_kg`)", "kg", "D", "Pololu micro metal gearmotor"),
        _row(
            f"float: elliptic cylinder {f.length_m:g} × {f.width_m:g} × {f.height_m:g} (`float.length_m`, "
            f"`float.width_m`, `float.height_m`), XPS {mat.float_density_kg_m3:g} kg/m³ "
            "(`materials.float_density_kg_m3`)",
            "m, kg/m³",
            "E",
            "a foam float that carries the swimmer at about 2/3 of its height",
        ),
        _row(
            f"float draft {f.draft_m:.3f} (`float.draft_m`)",
            "m",
            "E, checked",
            "buoyancy equilibrium (test `test_buoyancy_balances_the_weight`)",
        ),
        _row(
            f"housing {h.length_m:g} × {h.width_m:g} × {h.height_m:g} (`housing.length_m`, `housing.width_m`, "
            f"`housing.height_m`), wall {h.wall_m:g} (`housing.wall_m`), PLA",
            "m",
            "E",
            "sealed box for two 3.7 V cells, Arduino Nano 33 IoT, TB6612FNG",
        ),
        _row(
            f"housing contents {h.contents_mass_kg:g} kg (`housing.contents_mass_kg`), offset "
            f"({h.contents_offset_x_m * 1000:g}, {h.contents_offset_y_m * 1000:g}) mm (`housing.contents_offset_x_m`, "
            "`housing.contents_offset_y_m`)",
            "kg, m",
            "E",
            "cells ~2 × 25 g + electronics and wiring; the offset is a deliberate imperfection",
        ),
        _row(
            f"float body inertial (mass {body.mass:.4g} kg, CoM, full inertia)",
            "kg, m, kg·m²",
            "Dv",
            "trimesh: foam float + (outer − inner housing box, PLA) + contents block, parallel-axis sum",
        ),
        _row(f"gear ratio {m.gear_ratio:g} (`motor.gear_ratio`)", "–", "D", "Pololu 100:1 (exact ratio)"),
        _row(
            f"no-load speed {rpm:.0f} rpm = {m.no_load_speed_rad_s:.4g} rad/s (`motor.no_load_speed_rad_s`), stall "
            f"torque {m.stall_torque_nm * KGMM_PER_NM:.1f} kg·mm = {m.stall_torque_nm:.4g} N·m "
            f"(`motor.stall_torque_nm`) at {m.voltage_v:g} V (`motor.voltage_v`)",
            "",
            "D",
            "Pololu LP 6 V 100:1 row",
        ),
        _row(
            f"motor constant K = {k:.4g} V·s/rad",
            "",
            "Dv",
            f"K = V / (G ω_nl) = {m.voltage_v:g} / ({m.gear_ratio:g} × {m.no_load_speed_rad_s:.4g}) "
            "(`twin/motor.py`, docs/design.md §3.5)",
        ),
        _row(
            f"resistance R = {r:.4g} Ω",
            "",
            "Dv",
            f"R = K V / (τ_stall / G) = {k:.4g} × {m.voltage_v:g} / ({m.stall_torque_nm:.4g} / {m.gear_ratio:g}). "
            "This is MuJoCo's own `nominal` rule: the torque-speed line through the datasheet's no-load and stall "
            f"points. The datasheet's stall current ({m.stall_current_a:g} A, `motor.stall_current_a`, i.e. "
            f"{stall_ohm:.1f} Ω) is higher because the gearbox's losses are lumped into R here",
        ),
        _row(
            f"front / rear motor constant × {m.front_motorconst_scale:g} / × {m.rear_motorconst_scale:g} "
            "(`motor.front_motorconst_scale`, `motor.rear_motorconst_scale`)",
            "–",
            "E",
            "a few % manufacturing spread (the paper saw asymmetric motion)",
        ),
        _row(
            f"rotor inertia {m.rotor_inertia_kgm2:g} (`motor.rotor_inertia_kgm2`; armature, reflected × G² = "
            f"{m.rotor_inertia_kgm2 * m.gear_ratio**2:.2g})",
            "kg·m²",
            "E",
            "a 10 mm micro motor; not on the datasheet",
        ),
        _row(
            f"encoder {m.encoder_cpr:g} counts per motor turn (`motor.encoder_cpr`) → "
            f"{m.encoder_cpr * m.gear_ratio:.1f} per joint turn",
            "–",
            "D",
            "Pololu magnetic encoder",
        ),
        _row(
            f"rear link {g.rear_joint_zero_rad:g} rad ({math.degrees(g.rear_joint_zero_rad):.0f}°) off its encoder "
            f"zero (`geometry.rear_joint_zero_rad`), front {g.front_joint_zero_rad:g} "
            "(`geometry.front_joint_zero_rad`)",
            "rad",
            "E",
            "a link press-fitted on a D-shaft by hand; a deliberate imperfection. Not in the MJCF: the encoder model "
            "(`twin/sensors.py`) reads true angle − zero, and the analytic plant moves its ideal joints to "
            "reference + zero",
        ),
        _row(
            f"PD K_p = {p.pd.kp_v_per_rad:g} V/rad (`pd.kp_v_per_rad`), K_d = {p.pd.kd_v_s_per_rad:g} V·s/rad "
            f"(`pd.kd_v_s_per_rad`) at {p.pd.rate_hz:g} Hz (`pd.rate_hz`, E)",
            "",
            "Dv",
            "not in the MJCF (the microcontroller's loop, `twin/firmware.py`): designed by `purcell-twin motor` "
            "from K and τ identified on this model (docs/design.md §4.5)",
        ),
        _row(f"±{m.voltage_v:g} V control range (`motor.voltage_v`)", "V", "D", "supply and driver"),
        _row(
            f"water density {p.fluid.density_kg_m3:g} (`fluid.density_kg_m3`), viscosity "
            f"{p.fluid.viscosity_pa_s:.1e} (`fluid.viscosity_pa_s`)",
            "kg/m³, Pa·s",
            "S",
            "MuJoCo's `viscosity` is dynamic",
        ),
        _row(
            "MuJoCo fluid coefficients",
            "–",
            "–",
            "MuJoCo's defaults (0.5 0.25 1.5 1.0 1.0) for `native` / `native_complete`",
        ),
    ]
    text = [
        *rows,
        "",
        f"Buoyancy: the water displaced at the draft `float.draft_m` = {f.draft_m * 1000:g} mm is "
        f"{displaced_mass(p):.3f} kg; the swimmer weighs {float(sum(planar_bodies(p).mass)):.3f} kg.",
        f"The float's added mass (`hydro.float_added_mass`): `ellipsoid`, Lamb's ellipsoid of semi-axes "
        f"{f.length_m / 2:g} × {f.width_m / 2:g} × {f.draft_m:g} m (`float.length_m`/2, `float.width_m`/2, "
        f"`float.draft_m`), {ellipsoid[0]:.2g} kg along, {ellipsoid[1]:.2g} kg across, {ellipsoid[2]:.2g} kg·m² in "
        f"yaw; `strip`, 2-D strips of a plate 2 × {f.draft_m:g} m deep, {strip[0]:.2g} and {strip[1]:.2g} kg, "
        f"{strip[2]:.2g} kg·m²; `none`, the paper's. The float's quadratic drag: C_D {f.C_D:g} (`float.C_D`, E).",
    ]
    return "\n".join(text)


def _with_float_added_mass(p: Robot, form: str) -> Robot:
    """The parameters with the float's added mass of another form (for the table's comparison)."""
    return dataclasses.replace(p, hydro=dataclasses.replace(p.hydro, float_added_mass=form))  # type: ignore[type-var]
