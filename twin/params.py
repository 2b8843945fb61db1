"""The one source of truth for the robot: frozen parameter dataclasses with unit, provenance and valid range per
field, and the field constructors every section uses (the controllers' sections are in controllers.params, the
whole set in purcell_twin.settings.params).

Provenance is one of ``paper`` (stated in the seed paper), ``datasheet`` (Pololu, material data),
``derived`` (computed from other fields; the formula is given), ``standard`` (textbook constant) or
``estimate`` (our reasoned guess; the reason is given). Every field is addressable by a dotted path,
e.g. ``hydro.C_D`` or ``gait.period_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from twin.errors import ConfigError

PI_2 = math.pi / 2


def num(default, unit, prov, doc, lo=None, hi=None, lo_open=False):
    """A real-valued field in [lo, hi] (or (lo, hi] with lo_open)."""
    return field(
        default=default, metadata=dict(kind="num", unit=unit, prov=prov, doc=doc, lo=lo, hi=hi, lo_open=lo_open)
    )


def integer(default, prov, doc, lo=None, hi=None):
    """An integer field in [lo, hi]."""
    return field(default=default, metadata=dict(kind="int", unit="-", prov=prov, doc=doc, lo=lo, hi=hi, lo_open=False))


def flag(default, doc):
    """A boolean switch."""
    return field(default=default, metadata=dict(kind="bool", unit="-", prov="option", doc=doc))


def choice(default, options, doc):
    """A string chosen from a fixed set of options."""
    return field(
        default=default, metadata=dict(kind="choice", unit="-", prov="option", doc=doc, options=tuple(options))
    )


def pair_list(names, unit, doc, default=(), prov="option"):
    """A list of pairs of numbers: (alpha1, alpha2) shape-space corners in rad, (x, y) waypoints in m."""
    return field(default=default, metadata=dict(kind="pairs", names=names, unit=unit, prov=prov, doc=doc))


def optional_num(unit, doc):
    """A real value that, when left unset, is derived from the other parameters."""
    return field(
        default=None,
        metadata=dict(kind="optnum", unit=unit, prov="derived unless given", doc=doc, lo=0.0, hi=None, lo_open=False),
    )


def path_spec(default, doc):
    """A path: a built-in scenario name, ``waypoints`` (the list follow.waypoints), or a .csv/.toml waypoint
    file (read into follow.waypoints when the parameters are resolved)."""
    return field(default=default, metadata=dict(kind="pathspec", unit="-", prov="option", doc=doc))


def section(cls):
    """A nested section with its own defaults."""
    return field(default_factory=cls, metadata=dict(kind="section"))


@dataclass(frozen=True)
class Geometry:
    """Link lengths and cross-sections. Joint angles: positive folds an arm toward the central link's +y."""

    central_length_m: float = num(0.0405, "m", "paper", "length of the central link", 0.005, 0.5)
    front_length_m: float = num(0.14764, "m", "paper", "length of the front lateral link", 0.01, 1.0)
    rear_length_m: float = num(0.14764, "m", "paper", "length of the rear lateral link", 0.01, 1.0)
    link_height_m: float = num(
        0.020,
        "m",
        "estimate",
        "immersed height of a lateral link (paper gives a rectangular section; value lost)",
        0.001,
        0.2,
    )
    link_thickness_m: float = num(0.005, "m", "estimate", "thickness of a lateral link", 0.0005, 0.05)
    central_height_m: float = num(0.020, "m", "estimate", "immersed height of the central link", 0.001, 0.2)
    central_width_m: float = num(
        0.030, "m", "estimate", "width of the central link (houses both gearmotors)", 0.001, 0.2
    )
    joint_limit_rad: float = num(
        PI_2, "rad", "paper", "symmetric joint range of the mechanism, about +-pi/2", 0.05, PI_2
    )
    rear_joint_zero_rad: float = num(
        0.035,
        "rad",
        "estimate",
        "imperfection: true rear-joint angle when its "
        "encoder reads zero (link press-fitted on the motor shaft by hand, ~2 deg)",
        -0.2,
        0.2,
    )
    front_joint_zero_rad: float = num(
        0.0, "rad", "estimate", "imperfection: true front-joint angle when its encoder reads zero", -0.2, 0.2
    )


@dataclass(frozen=True)
class Materials:
    """Densities of the solids."""

    pla_density_kg_m3: float = num(1240.0, "kg/m^3", "datasheet", "PLA (links, housing shell)", 100.0, 5000.0)
    float_density_kg_m3: float = num(35.0, "kg/m^3", "estimate", "closed-cell XPS foam of the float", 5.0, 900.0)


@dataclass(frozen=True)
class Float:
    """The buoyant float at the surface, rigidly fixed above the central link."""

    length_m: float = num(0.12, "m", "estimate", "float length along the central link", 0.01, 1.0)
    width_m: float = num(0.08, "m", "estimate", "float width", 0.01, 1.0)
    height_m: float = num(0.03, "m", "estimate", "float height", 0.005, 0.5)
    draft_m: float = num(
        0.022,
        "m",
        "estimate",
        "immersed depth of the float; buoyancy balances the swimmer's weight near this value (checked in the tests)",
        0.0,
        0.5,
    )
    C_D: float = num(1.0, "-", "estimate", "drag coefficient of the float's immersed part (bluff block)", 0.0, 5.0)


@dataclass(frozen=True)
class Housing:
    """The sealed electronics housing on the float: a PLA shell with its contents."""

    length_m: float = num(0.09, "m", "estimate", "outer length", 0.01, 0.5)
    width_m: float = num(0.06, "m", "estimate", "outer width", 0.01, 0.5)
    height_m: float = num(0.035, "m", "estimate", "outer height", 0.005, 0.5)
    wall_m: float = num(0.002, "m", "estimate", "shell wall thickness", 0.0005, 0.02)
    contents_mass_kg: float = num(
        0.075, "kg", "estimate", "two 3.7 V cells, Arduino Nano 33 IoT, TB6612FNG, LEDs, buttons, wiring", 0.0, 2.0
    )
    contents_offset_x_m: float = num(
        0.003, "m", "estimate", "imperfection: contents' centre of mass ahead of the housing centre", -0.05, 0.05
    )
    contents_offset_y_m: float = num(
        0.002, "m", "estimate", "imperfection: contents' centre of mass to the +y side", -0.05, 0.05
    )


@dataclass(frozen=True)
class Motor:
    """Pololu 6 V micro metal gearmotor, low-power 100:1 version, with magnetic encoder."""

    voltage_v: float = num(6.0, "V", "datasheet", "rated and supply voltage (+-) of the driver", 0.5, 24.0)
    stall_torque_nm: float = num(
        7.4e-3 * 9.80665, "N*m", "datasheet", "output stall torque at the rated voltage, 7.4 kg*mm", 1e-4, 10.0
    )
    no_load_speed_rad_s: float = num(
        130 * 2 * math.pi / 60, "rad/s", "datasheet", "output no-load speed at the rated voltage, 130 rpm", 0.1, 1000.0
    )
    stall_current_a: float = num(0.36, "A", "datasheet", "stall current (reported only)", 0.001, 20.0)
    gear_ratio: float = num(100.37, "-", "datasheet", "gearbox ratio", 1.0, 1000.0)
    rotor_inertia_kgm2: float = num(
        1.0e-9,
        "kg*m^2",
        "estimate",
        "rotor inertia of a 10 mm micro motor (not on the datasheet); reflected by the gear ratio squared",
        0.0,
        1e-5,
    )
    mass_kg: float = num(0.0095, "kg", "datasheet", "gearmotor mass", 0.0, 0.2)
    encoder_cpr: int = integer(
        12, "datasheet", "encoder counts per motor revolution (both edges, both channels)", 1, 100000
    )
    front_motorconst_scale: float = num(
        1.03,
        "-",
        "estimate",
        "imperfection: front motor constant relative to nominal (a few % manufacturing spread)",
        0.5,
        2.0,
    )
    rear_motorconst_scale: float = num(
        0.97, "-", "estimate", "imperfection: rear motor constant relative to nominal", 0.5, 2.0
    )


@dataclass(frozen=True)
class Fluid:
    """The water and its uniform current."""

    density_kg_m3: float = num(1000.0, "kg/m^3", "standard", "water density", 0.0, 2000.0)
    viscosity_pa_s: float = num(1.0e-3, "Pa*s", "standard", "dynamic viscosity of water", 0.0, 10.0)
    current_x_mps: float = num(0.0, "m/s", "option", "uniform current, world x", -2.0, 2.0)
    current_y_mps: float = num(0.0, "m/s", "option", "uniform current, world y", -2.0, 2.0)


@dataclass(frozen=True)
class LinkCoefficients:
    """Per-link hydrodynamic coefficients given directly; an unset field is derived (see twin.coefficients)."""

    c_t: float | None = optional_num("N*s^2/m^2", "quadratic tangential drag")
    c_n: float | None = optional_num("N*s^2/m^2", "quadratic normal drag")
    c_t_lin: float | None = optional_num("N*s/m", "linear tangential drag")
    c_n_lin: float | None = optional_num("N*s/m", "linear normal drag")
    mu_t: float | None = optional_num("kg", "tangential added mass")
    mu_n: float | None = optional_num("kg", "normal added mass")
    lambda1: float | None = optional_num("kg*m^2", "added moment of inertia")
    lambda2: float | None = optional_num("N*m*s", "linear rotational drag")
    lambda3: float | None = optional_num("N*m*s^2", "quadratic rotational drag")


@dataclass(frozen=True)
class Hydro:
    """Hydrodynamic model and coefficients (Morison/Kelasidi style, docs/design.md §2; the twin's models §3.3)."""

    model: str = choice(
        "morison",
        ("morison", "native_complete", "native"),
        "twin fluid model: per-link Morison forces, MuJoCo ellipsoid plus the missing added "
        "mass, or MuJoCo ellipsoid alone",
    )
    added_mass_form: str = choice(
        "kirchhoff", ("kirchhoff", "inertial", "kelasidi"), "velocity terms of the added mass (docs/design.md §2.3)"
    )
    C_f: float = num(0.03, "-", "estimate", "skin-friction coefficient (ref [45] value)", 0.0, 1.0)
    C_D: float = num(2.0, "-", "estimate", "normal drag coefficient (2-D flat plate)", 0.0, 5.0)
    C_A: float = num(1.0, "-", "estimate", "normal added-mass coefficient (slender plate)", 0.0, 5.0)
    C_M: float = num(1.0, "-", "estimate", "added-inertia coefficient (ref [45] form only)", 0.0, 5.0)
    linear_drag: bool = flag(True, "resistive-force (viscous) drag")
    quadratic_drag: bool = flag(True, "quadratic (pressure and skin) drag")
    added_mass: bool = flag(True, "added mass and its velocity terms")
    rotational_drag: str = choice(
        "pressure",
        ("pressure", "skin"),
        "quadratic rotational drag of a link: flat-paddle pressure drag, or ref [45] skin friction",
    )
    added_inertia: str = choice(
        "strip", ("strip", "kelasidi"), "added moment of inertia: strip theory mu_n L^2/12, or the ref [45] formula"
    )
    float_drag: bool = flag(True, "drag of the float's immersed part (the paper suspects it is unmodelled)")
    float_added_mass: str = choice(
        "ellipsoid",
        ("ellipsoid", "strip", "none"),
        "added mass of the float's immersed part, half of its double body (mirrored in the free surface, a "
        "rigid lid at Froude number ~0.02): Lamb's ellipsoid of semi-axes (length/2, width/2, draft), 3-D; or "
        "strip theory of a plate of depth 2 draft, 2-D sections, an upper estimate (no flow around the ends: "
        "2.8x the ellipsoid's along, 2.1x across, 19x in yaw for this round float); or none (the paper's model)",
    )
    viscous_resistance: str = choice(
        "per_link",
        ("per_link", "uniform"),
        "resistive-force (low-Reynolds) drag per unit length: each link's own slender-body value, or the "
        "classic Purcell swimmer's, one value for every link (that of a rod as long as the whole swimmer "
        "with the lateral links' section)",
    )
    central: LinkCoefficients = section(LinkCoefficients)
    front: LinkCoefficients = section(LinkCoefficients)
    rear: LinkCoefficients = section(LinkCoefficients)
    float: LinkCoefficients = section(LinkCoefficients)  # the float's immersed part


@dataclass(frozen=True)
class PD:
    """The joint PD on the microcontroller (gains designed by controllers.pd_design from the identified motors)."""

    rate_hz: float = num(200.0, "Hz", "estimate", "PD update rate of the Arduino loop", 1.0, 10000.0)
    kp_v_per_rad: float = num(
        4.785,
        "V/rad",
        "derived",
        "proportional gain: `purcell-twin motor` on the prototype (identified K, tau; pole for pd.settling_time_s)",
        0.0,
        1000.0,
    )
    kd_v_s_per_rad: float = num(
        0.1441,
        "V*s/rad",
        "derived",
        "derivative gain: tau * Kp, cancelling the motor pole (`purcell-twin motor`)",
        0.0,
        100.0,
    )
    derivative_filter_s: float = num(0.01, "s", "estimate", "time constant of the derivative filter", 0.0, 1.0)
    settling_time_s: float = num(
        0.5, "s", "paper", "design target: 2 % settling time of a full-range step, with no overshoot", 0.05, 10.0
    )

    @property
    def period_s(self) -> float:
        """The control period, 1 / rate_hz, s."""
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class Sim:
    """Integration settings of the twin and the analytic model."""

    # the largest step that divides the PD period and keeps every gait and primitive within 0.5 % of the
    # 0.25 ms result with the default hydro model (scripts/timestep_study.py; the README's table)
    timestep_s: float = num(0.0025, "s", "option", "MuJoCo physics step; must divide the PD period", 1e-5, 0.05)
    integrator: str = choice("implicitfast", ("implicitfast", "implicit", "euler"), "MuJoCo integrator")
    regime: str = choice(
        "inertial",
        ("inertial", "stokes"),
        "analytic model: full inertial model, or the classic low-Reynolds kinematic limit",
    )
    # 1e-8 rather than 1e-6: LSODA's result then varies smoothly with the parameters (to 3e-9 of the
    # displacement per cycle, against 2e-7 at 1e-6), which the calibration's finite differences need
    rtol: float = num(1e-8, "-", "option", "odeint (LSODA) relative tolerance of the analytic model", 1e-13, 1e-2)
    atol: float = num(1e-11, "-", "option", "odeint (LSODA) absolute tolerance (m, rad, m/s, rad/s)", 1e-15, 1e-2)
    sample_rate_hz: float = num(100.0, "Hz", "option", "rate of recorded samples", 1.0, 10000.0)
    loop: str = choice(
        "compiled",
        ("compiled", "python"),
        "the twin's physics steps of a control period: one numba loop calling MuJoCo's C library, or the "
        "Python reference (the same trajectory, slower)",
    )


@dataclass(frozen=True)
class Mocap:
    """The motion-capture system that tracks the float (the only position feedback of the follower)."""

    rate_hz: float = num(10.0, "Hz", "paper", "capture rate of the float's pose", 0.1, 1000.0)
    delay_s: float = num(0.1, "s", "estimate", "latency from capture to the controller (radio link)", 0.0, 10.0)
    noise_m: float = num(0.002, "m", "estimate", "standard deviation of the position noise", 0.0, 1.0)
    noise_rad: float = num(0.01, "rad", "estimate", "standard deviation of the yaw noise", 0.0, 1.0)
    loss: float = num(0.0, "-", "option", "probability that a sample never arrives", 0.0, 0.95)
    seed: int = integer(0, "option", "seed of the noise and the losses", 0, 2**63 - 1)


class Robot(Protocol):
    """The sections of a parameter set the twin reads: the robot, its water, its firmware, the simulation
    and the motion capture (the application's full set adds the controllers' sections)."""

    @property
    def geometry(self) -> Geometry: ...

    @property
    def materials(self) -> Materials: ...

    @property
    def float(self) -> Float: ...

    @property
    def housing(self) -> Housing: ...

    @property
    def motor(self) -> Motor: ...

    @property
    def fluid(self) -> Fluid: ...

    @property
    def hydro(self) -> Hydro: ...

    @property
    def pd(self) -> PD: ...

    @property
    def sim(self) -> Sim: ...

    @property
    def mocap(self) -> Mocap: ...

    def __hash__(self) -> int: ...  # frozen: the derived properties are cached on it


def whole_periods(duration_s: float, period_s: float, name: str | None = None) -> int:
    """The number of control periods in ``duration_s``; refused unless it is a whole number (the error names
    the parameter ``name`` where the duration is one, and the nearest durations that are)."""
    periods = duration_s / period_s
    n = round(periods)
    if abs(n - periods) > 1e-6:
        if name is None:
            raise ConfigError(f"advance({duration_s:g} s) is not a whole number of control periods ({period_s:g} s)")
        nearest = " or ".join(f"{k * period_s:g} s" for k in sorted({max(math.floor(periods), 1), math.ceil(periods)}))
        raise ConfigError(
            f"{name} = {duration_s:g} s is not a whole number of the twin's control periods (1/pd.rate_hz = "
            f"{period_s:g} s): {nearest}"
        )
    return n


def steps_per_control(params: Robot) -> int:
    """Physics steps per PD period; refused unless the timestep divides the period exactly."""
    period = params.pd.period_s
    ratio = period / params.sim.timestep_s
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise ConfigError(
            f"sim.timestep_s = {params.sim.timestep_s:g} s must divide the PD period "
            f"1/pd.rate_hz = {period:g} s into a whole number of steps"
        )
    return round(ratio)
