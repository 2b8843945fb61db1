"""The robot's parts on their own: the firmware PD, the encoders, the compiled dcmotors, the element loads'
frame convention and the hydrodynamic coefficients with their overrides and switches."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from purcell_twin.settings import config
from twin.coefficients import element_coefficients, lamb_ellipsoid
from twin.firmware import JointPD
from twin.mjcf import JOINTS, Addresses, compile_model
from twin.params import PD
from twin.planar import COEFFICIENTS, FORMS, element_load
from twin.sensors import Encoder

H = 0.005  # s, the firmware's 200 Hz period


def test_the_pd_is_kp_e_plus_a_filtered_derivative_clipped_to_the_supply():
    """Backward Euler of D = kd s / (tf s + 1) e: a unit error step gives D = kd / (tf + h) at the first
    update after it, decaying by tf / (tf + h) per period; u = kp e + D, clipped to +-v_max."""
    kp, kd, tf = 2.0, 0.1, 0.01
    pd = JointPD(PD(kp_v_per_rad=kp, kd_v_s_per_rad=kd, derivative_filter_s=tf), 100.0, H)
    pd.reset(np.zeros(2))
    assert pd.update(np.zeros(2), np.zeros(2)) == pytest.approx([0.0, 0.0])
    first = pd.update(np.array([1.0, -1.0]), np.zeros(2))
    d0 = kd / (tf + H)
    np.testing.assert_allclose(first, [kp + d0, -(kp + d0)], rtol=1e-12)
    second = pd.update(np.array([1.0, -1.0]), np.zeros(2))
    np.testing.assert_allclose(second, [kp + d0 * tf / (tf + H), -(kp + d0 * tf / (tf + H))], rtol=1e-12)
    clipped = JointPD(PD(kp_v_per_rad=kp, kd_v_s_per_rad=kd, derivative_filter_s=tf), 6.0, H)
    clipped.reset(np.zeros(2))
    np.testing.assert_allclose(clipped.update(np.array([10.0, -10.0]), np.zeros(2)), [6.0, -6.0])


def test_no_derivative_kick_on_the_first_update():
    """Started on a reference away from the held angle, the first update has no derivative term."""
    pd = JointPD(PD(kp_v_per_rad=2.0, kd_v_s_per_rad=0.1, derivative_filter_s=0.01), 100.0, H)
    pd.reset(np.zeros(2))
    np.testing.assert_allclose(pd.update(np.array([0.5, 0.2]), np.zeros(2)), [1.0, 0.4], rtol=1e-12)


def test_the_encoder_counts_from_its_zero_in_steps_of_one_count(prototype):
    """Resolution 2 pi / (cpr G) = 5.2 mrad; readings are whole counts of (true - zero)."""
    enc = Encoder(prototype)
    step = 2 * math.pi / (prototype.motor.encoder_cpr * prototype.motor.gear_ratio)
    assert enc.resolution_rad == pytest.approx(step, rel=1e-15)
    zero = np.array([prototype.geometry.rear_joint_zero_rad, prototype.geometry.front_joint_zero_rad])
    true = zero + np.array([[0.0, 0.0], [0.51 * step, -0.49 * step], [10.2 * step, -3.7 * step]])
    np.testing.assert_allclose(enc.read(true) / step, [[0, 0], [1, 0], [10, -4]], atol=1e-9)
    assert zero[0] != 0.0  # the prototype's rear link is mounted off its encoder zero


def test_the_compiled_dcmotors_give_the_datasheets_stall_torque_and_no_load_speed(prototype):
    """MuJoCo's own dcmotor (mj_forward, not the constants' arithmetic) at the rated voltage: the output torque
    is the datasheet's stall torque at rest, zero at the no-load speed and linear between and beyond them (the
    motor constant's spread s scales both: torque s tau_stall, no-load speed w_nl / s), opposite for -V,
    proportional to the voltage, and a command beyond the supply is clipped to it. Exact to round-off
    (measured: 1e-17 N m at no load); a resistance without the gear ratio is off by a factor 100, a motor
    without its spread by 3 %."""
    m = prototype.motor
    model = compile_model(prototype)
    data = mujoco.MjData(model)
    for joint, act in zip(JOINTS, Addresses(model).actuators):
        s = getattr(m, f"{joint}_motorconst_scale")
        dof = model.joint(f"{joint}_joint").dofadr[0]

        def output_torque(volts, speed_rad_s, act=act, dof=dof):
            mujoco.mj_resetData(model, data)
            data.ctrl[act] = volts
            data.qvel[dof] = speed_rad_s
            mujoco.mj_forward(model, data)
            return float(data.qfrc_actuator[dof])

        stall, no_load = s * m.stall_torque_nm, m.no_load_speed_rad_s / s
        for fraction in (0.0, 0.25, 0.5, 1.0, 1.5):
            expected = stall * (1 - fraction)
            assert output_torque(m.voltage_v, fraction * no_load) == pytest.approx(expected, rel=1e-9, abs=1e-12)
            assert output_torque(-m.voltage_v, -fraction * no_load) == pytest.approx(-expected, rel=1e-9, abs=1e-12)
        assert output_torque(0.5 * m.voltage_v, 0.0) == pytest.approx(0.5 * stall, rel=1e-12)
        assert output_torque(3 * m.voltage_v, 0.0) == pytest.approx(stall, rel=1e-12)
        assert output_torque(-3 * m.voltage_v, 0.0) == pytest.approx(-stall, rel=1e-12)


@pytest.mark.parametrize("form", ["inertial", "kirchhoff", "kelasidi"])
def test_pure_axial_motion_gives_a_purely_axial_force(prototype, form):
    """An element moving along itself, not turning, in still water: the load lies along its heading and
    opposes the motion (the element frame: t along the link, n across it)."""
    co = element_coefficients(prototype).table[:, 1]  # the rear link, a column as planar_terms passes it
    heading = 0.7
    for speed in (0.05, -0.03):
        fx, fy, tau = element_load(
            heading, speed * math.cos(heading), speed * math.sin(heading), 0.0, 0.0, 0.0, co, int(FORMS[form])
        )
        along = fx * math.cos(heading) + fy * math.sin(heading)
        across = -fx * math.sin(heading) + fy * math.cos(heading)
        assert abs(across) < 1e-15 and abs(tau) < 1e-15  # round-off of u_n = 0
        assert along * speed < 0


def test_link_coefficients_follow_their_formulas(prototype):
    """docs/design.md §2.5 for the rear link: a = h/2, b = t/2, c_t = rho pi C_f (a+b)/2 L / 2, c_n = rho C_D a L,
    mu_n = rho pi C_A a^2 L, lambda1 = mu_n L^2 / 12 (strip), lambda3 = rho C_D 2a L^4 / 64 (pressure)."""
    p, g = prototype, prototype.geometry
    rho, L, a, b = p.fluid.density_kg_m3, g.rear_length_m, g.link_height_m / 2, g.link_thickness_m / 2
    co = element_coefficients(p)
    mu_n = rho * math.pi * p.hydro.C_A * a**2 * L
    expected = {
        "c_t": 0.5 * rho * math.pi * p.hydro.C_f * (a + b) / 2 * L,
        "c_n": 0.5 * rho * p.hydro.C_D * 2 * a * L,
        "mu_n": mu_n,
        "lambda1": mu_n * L**2 / 12,
        "lambda3": rho * p.hydro.C_D * 2 * a * L**4 / 64,
    }
    for name, value in expected.items():
        assert getattr(co, name)[1] == pytest.approx(value, rel=1e-12), name
    f = p.float  # the float with hydro.float_added_mass = strip: half of a plate of depth 2 draft, rho pi d^2 / 2
    strip = element_coefficients(config.apply(p, dotted={"hydro.float_added_mass": "strip"}))
    assert strip.c_n[3] == pytest.approx(0.5 * rho * f.C_D * f.draft_m * f.length_m, rel=1e-12)
    assert strip.mu_n[3] == pytest.approx(rho * math.pi * f.draft_m**2 / 2 * f.length_m, rel=1e-12)
    assert strip.mu_t[3] == pytest.approx(rho * math.pi * f.draft_m**2 / 2 * f.width_m, rel=1e-12)
    assert strip.lambda1[3] == pytest.approx(rho * math.pi * f.draft_m**2 / 2 * (f.length_m**3 + f.width_m**3) / 12)


@pytest.mark.parametrize("semi_axes", [(0.06, 0.04, 0.022), (0.04, 0.06, 0.022), (0.1, 0.01, 0.05), (0.03, 0.03, 0.03)])
def test_float_ellipsoid_added_mass_is_mujocos(semi_axes):
    """Lamb's ellipsoid (twin.coefficients, scipy quadrature) against MuJoCo's own virtual masses and inertia
    of an ellipsoid geom (its quadrature, in geom_fluid): measured within 3.3e-7 relative for the float's
    shape, 8.1e-7 for the slender one (MuJoCo integrates numerically); a wrong shape integral or a swapped
    axis is off by tens of %."""
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="b")
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=list(semi_axes), fluid_ellipsoid=1)
    fluid = spec.compile().geom_fluid[0]
    m_x, m_y, i_z = lamb_ellipsoid(*semi_axes, density=1.0)
    assert m_x == pytest.approx(fluid[6], rel=3e-6)
    assert m_y == pytest.approx(fluid[7], rel=3e-6)
    assert i_z == pytest.approx(fluid[11], rel=3e-6, abs=1e-9 * fluid[7] * max(semi_axes) ** 2)


def test_float_added_mass_is_half_its_double_body(prototype):
    """The default float: half of Lamb's ellipsoid of depth 2 draft; a sphere's added mass is half its
    displaced mass (exact)."""
    f, rho = prototype.float, prototype.fluid.density_kg_m3
    co = element_coefficients(prototype)
    full = lamb_ellipsoid(f.length_m / 2, f.width_m / 2, f.draft_m, rho)
    assert (co.mu_t[3], co.mu_n[3], co.lambda1[3]) == pytest.approx(tuple(v / 2 for v in full), rel=1e-12)
    assert lamb_ellipsoid(1.0, 1.0, 1.0, 1.0) == pytest.approx((2 * math.pi / 3, 2 * math.pi / 3, 0.0), rel=1e-9)
    none = element_coefficients(config.apply(prototype, dotted={"hydro.float_added_mass": "none"}))
    assert none.mu_n[3] == none.mu_t[3] == none.lambda1[3] == 0.0


def test_per_link_overrides_and_switches_reach_the_coefficients(prototype):
    given = config.apply(
        prototype, dotted={"hydro.front.mu_n": 0.05, "hydro.central.c_t": 0.7, "hydro.float.lambda1": 2e-5}
    )
    co = element_coefficients(given)
    assert co.mu_n[2] == 0.05 and co.c_t[0] == 0.7 and co.lambda1[3] == 2e-5
    assert co.mu_n[1] == element_coefficients(prototype).mu_n[1]  # the other links keep theirs
    for switch, names in (
        ("linear_drag", ("c_t_lin", "c_n_lin", "lambda2")),
        ("quadratic_drag", ("c_t", "c_n", "lambda3")),
        ("added_mass", ("mu_t", "mu_n", "lambda1")),
    ):
        off = element_coefficients(config.apply(prototype, dotted={f"hydro.{switch}": False}))
        for name in COEFFICIENTS:
            if name in names:
                assert not np.any(getattr(off, name)), (switch, name)
            else:
                np.testing.assert_array_equal(getattr(off, name), getattr(element_coefficients(prototype), name))


def test_the_rotational_switches_give_their_formulas(prototype):
    """Per link (central, rear, front; a = half the height, b = half the thickness, l = L/2): the default
    pressure drag is the moment of 1/2 rho C_D h (w s)|w s| over the link (integrated here by quadrature),
    ``skin`` ref. [45]'s rho pi C_f (a + b) l^4 / 8, far smaller for a flat paddle; ``kelasidi``'s added
    inertia rho pi C_M (a^2 - b^2)^2 l^3 / 12, orders of magnitude below the strip value (docs/design.md)."""
    from scipy.integrate import quad

    p, g, h = prototype, prototype.geometry, prototype.hydro
    rho = p.fluid.density_kg_m3
    links = [
        (g.central_length_m, g.central_height_m, g.central_width_m),
        (g.rear_length_m, g.link_height_m, g.link_thickness_m),
        (g.front_length_m, g.link_height_m, g.link_thickness_m),
    ]
    base = element_coefficients(p)
    skin = element_coefficients(config.apply(p, dotted={"hydro.rotational_drag": "skin"}))
    kelasidi = element_coefficients(config.apply(p, dotted={"hydro.added_inertia": "kelasidi"}))
    for k, (length, height, thickness) in enumerate(links):
        a, b, l = height / 2, thickness / 2, length / 2
        pressure = quad(lambda s, hh=height: 0.5 * rho * h.C_D * hh * abs(s) ** 3, -l, l)[0]  # w = 1 rad/s
        assert base.lambda3[k] == pytest.approx(pressure, rel=1e-10)
        assert skin.lambda3[k] == pytest.approx(rho * math.pi * h.C_f * (a + b) * l**4 / 8, rel=1e-12)
        assert skin.lambda3[k] < 0.1 * base.lambda3[k]
        assert kelasidi.lambda1[k] == pytest.approx(rho * math.pi * h.C_M * (a**2 - b**2) ** 2 * l**3 / 12, rel=1e-12)
        assert kelasidi.lambda1[k] < 1e-2 * base.lambda1[k]
    for name in COEFFICIENTS:  # the float's column and the other coefficients are the default's
        for switched, changed in ((skin, "lambda3"), (kelasidi, "lambda1")):
            columns = slice(3, 4) if name == changed else slice(None)
            np.testing.assert_array_equal(getattr(switched, name)[columns], getattr(base, name)[columns])
