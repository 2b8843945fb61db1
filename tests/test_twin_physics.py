"""Physics of the MuJoCo twin: added mass, energy, momentum, currents, timestep convergence, divergence."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from controllers.gaits import make_gait
from purcell_twin.settings import config
from twin.errors import ConfigError, SimulationDiverged
from twin.mass_properties import planar_bodies
from twin.mjcf import Addresses
from twin.trajectory import per_cycle
from twin.twin_plant import TwinPlant

NO_DRAG = {"hydro.linear_drag": False, "hydro.quadratic_drag": False, "hydro.float_drag": False}


def lamb_lateral_added_mass(density: float, semi_axes) -> float:
    """Added mass (kg) of an ellipsoid moving along its second axis, from Lamb's closed form:
    rho V alpha / (2 - alpha), alpha = a b c int_0^inf dl / ((b^2 + l) sqrt((a^2+l)(b^2+l)(c^2+l)))."""
    from scipy.integrate import quad

    axes = np.asarray(semi_axes, dtype=float)
    alpha = (
        np.prod(axes)
        * quad(lambda s: 1.0 / ((axes[1] ** 2 + s) * np.sqrt(np.prod(axes**2 + s))), 0, np.inf, limit=200)[0]
    )
    return density * 4 / 3 * np.pi * np.prod(axes) * alpha / (2 - alpha)


def expected_lateral_added_mass(params) -> dict:
    """Per body, computed here and not by the code under test: strip theory rho pi C_A a^2 L for the
    ``morison`` links and the float's ``hydro.float_added_mass`` (its element is on the central link),
    Lamb's ellipsoid for each fluid geom of ``native_complete``
    (its semi-axes are the boxes' half sizes and the float's wetted ellipsoid), nothing for ``native``."""
    g, rho, model = params.geometry, params.fluid.density_kg_m3, params.hydro.model
    if model == "native":
        return dict.fromkeys(("central_link", "rear_link", "front_link", "float"), 0.0)
    f = params.float
    if model == "morison":
        strip = rho * np.pi * params.hydro.C_A / 4
        half_double_body = {  # the float's immersed part, half of its double body (mirrored in the surface)
            "strip": rho * np.pi * f.draft_m**2 / 2 * f.length_m,
            "ellipsoid": lamb_lateral_added_mass(rho, (f.length_m / 2, f.width_m / 2, f.draft_m)) / 2,
            "none": 0.0,
        }[params.hydro.float_added_mass]
        return {
            "central_link": strip * g.central_height_m**2 * g.central_length_m + half_double_body,
            "rear_link": strip * g.link_height_m**2 * g.rear_length_m,
            "front_link": strip * g.link_height_m**2 * g.front_length_m,
            "float": 0.0,
        }
    link = (g.rear_length_m / 2, g.link_thickness_m / 2, g.link_height_m / 2)
    return {
        "central_link": lamb_lateral_added_mass(
            rho, (g.central_length_m / 2, g.central_width_m / 2, g.central_height_m / 2)
        )
        + lamb_lateral_added_mass(rho, (f.length_m / 2, f.width_m / 2, f.draft_m / 2)),  # the float's, too
        "rear_link": lamb_lateral_added_mass(rho, link),
        "front_link": lamb_lateral_added_mass(rho, (g.front_length_m / 2, *link[1:])),
        "float": 0.0,
    }


def _lateral_push(params, accel=0.5):
    """Straight swimmer at rest, each body pushed sideways by accel x (its mass + its expected added mass):
    returns the resulting accelerations of q = (x, y, theta, rear, front)."""
    plant = TwinPlant(params)
    m, d = plant.model, plant.data
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
    bodies = planar_bodies(params)
    added = expected_lateral_added_mass(params)
    for name in added:
        body = m.body(name).id
        d.xfrc_applied[body, 1] = accel * (m.body_mass[body] + added[name])
    (plant.hook.step if plant.hook else mujoco.mj_step)(m, d)
    return d.qacc[Addresses(m).dof], bodies


@pytest.mark.parametrize(
    "model, float_added_mass",
    [("morison", "strip"), ("morison", "ellipsoid"), ("morison", "none"), ("native_complete", "strip")],
)
def test_sideways_push_accelerates_as_mass_plus_added_mass(symmetric, model, float_added_mass):
    """A uniform acceleration of the straight swimmer, if the twin's added mass is the expected one. The
    tolerance is MuJoCo's quadrature of the ellipsoid integrals: up to 6e-7 of a link's added mass against
    Lamb's (measured), over a 7 cm lever arm about 2e-6 rad/s^2 at the joints; a missing or doubled added
    mass is off by some 10 % of 0.5 m/s^2."""
    params = config.apply(symmetric, dotted={"hydro.model": model, "hydro.float_added_mass": float_added_mass})
    qacc, _ = _lateral_push(params)
    np.testing.assert_allclose(qacc, [0, 0.5, 0, 0, 0], atol=1e-5)


def test_native_model_has_no_added_inertia(symmetric):
    """The same push on MuJoCo's native model accelerates faster: only the body mass resists."""
    qacc, bodies = _lateral_push(config.apply(symmetric, dotted={"hydro.model": "native"}))
    assert qacc[1] == pytest.approx(0.5, rel=1e-9)  # pushed by 0.5 x body mass alone (no hook)


def _kinetic_energy(plant):
    m, d = plant.model, plant.data
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    added, _ = plant.hook.terms(d)
    q_dof = Addresses(m).dof
    full[np.ix_(q_dof, q_dof)] += added
    return 0.5 * d.qvel @ full @ d.qvel


def test_kirchhoff_added_mass_conserves_energy_of_body_and_fluid(symmetric):
    """All drag off, motors off (joints free), 2 s of free motion: body + fluid energy within 0.1 %."""
    plant = TwinPlant(config.apply(symmetric, dotted={**NO_DRAG, "hydro.added_mass_form": "kirchhoff"}))
    plant.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
    plant.reset(shape=(0.3, -0.2), velocity=(0.02, -0.015, 0.3))
    plant.data.qvel[Addresses(plant.model).dof[3:]] = [-0.1, 0.15]  # rear, front
    start = _kinetic_energy(plant)
    for _ in range(2000):
        plant.hook.step(plant.model, plant.data)
    assert abs(_kinetic_energy(plant) - start) / start < 1e-3


def _com_drift(params):
    plant = TwinPlant(params)
    gait = make_gait("square", 0.6, 2.0)
    plant.reset(shape=gait.start)
    plant.set_reference(gait)
    centre = plant.model.body("central_link").id
    coms = []
    for _ in range(8):
        plant.advance(0.5)
        coms.append(plant.data.subtree_com[centre][:2].copy())
    return np.max(np.abs(np.array(coms) - coms[0])), np.ptp(plant.trajectory().pose[:, 0])


def test_no_fluid_no_drift(symmetric):
    """Fluid off, motors running a gait: internal forces only, so the centre of mass stays put. The
    semi-implicit integrator conserves momentum only to O(dt): the drift shrinks with the step, in
    proportion. Measured: 58 um at the default 2.5 ms, 23 um at 1 ms, 5.8 um at 0.25 ms (ratio 0.100)."""
    dry = {"fluid.density_kg_m3": 0.0, "fluid.viscosity_pa_s": 0.0}
    drift, motion = _com_drift(config.apply(symmetric, dotted={**dry, "sim.timestep_s": 0.0025}))
    finer, _ = _com_drift(config.apply(symmetric, dotted={**dry, "sim.timestep_s": 0.00025}))
    assert motion > 1e-4  # the central link does move (by ~1 mm)
    assert drift < 1e-4
    assert finer / drift == pytest.approx(0.1, abs=0.02)  # first order: a tenth of the step, a tenth of the drift


@pytest.mark.parametrize("model", ["morison", "native_complete", "native"])
def test_passive_swimmer_drifts_with_the_current(symmetric, model):
    """Motors holding a straight shape in a 0.1 m/s current: the swimmer accelerates toward the water's
    velocity (quadratic drag, so it approaches V as t / (t + tau)) and never overtakes it."""
    params = config.apply(symmetric, dotted={"hydro.model": model, "fluid.current_x_mps": 0.1})
    plant = TwinPlant(params)
    plant.reset()
    plant.advance(40.0)
    vx = plant.trajectory().velocity[:, 0]
    assert np.all(np.diff(vx) > -1e-6) and vx.max() < 0.1 * 1.001
    assert vx[-1] > 0.08
    assert np.max(np.abs(plant.trajectory().velocity[:, 1])) < 1e-3


@pytest.mark.parametrize("amplitude, period", [(np.pi / 4, 4.0), (1.4, 2.0)])
def test_results_converge_as_the_timestep_shrinks(prototype, amplitude, period):
    """The default step against 0.25 ms, on the default square gait and on the follower's translation
    primitive: the per-cycle distance within the timestep study's 0.5 % (cycles 2-3, after the start
    transient). Measured: at most 0.18 % and 0.46 %; at 5 ms the primitive is 1.0 % off."""
    gait = make_gait("square", amplitude, period)
    runs = [
        per_cycle(TwinPlant(config.apply(prototype, dotted={"sim.timestep_s": dt})).run_gait(gait, 3))
        for dt in (prototype.sim.timestep_s, 0.00025)
    ]
    for coarse, fine in zip(runs[0][1:], runs[1][1:]):
        assert np.hypot(coarse["dx_m"], coarse["dy_m"]) == pytest.approx(
            np.hypot(fine["dx_m"], fine["dy_m"]), rel=0.005
        )


def test_divergence_raises_and_keeps_the_record(prototype):
    plant = TwinPlant(prototype)
    plant.advance(0.1)
    recorded = len(plant.trajectory().t)
    plant.data.qvel[0] = np.nan
    with pytest.raises(SimulationDiverged) as info:
        plant.advance(0.1)
    assert info.value.time_s > 0.1 and "at t =" in str(info.value)
    assert len(plant.trajectory().t) == recorded  # what was recorded before is kept


def test_advance_needs_whole_control_periods(prototype):
    with pytest.raises(ConfigError, match="whole number of control periods"):
        TwinPlant(prototype).advance(0.0123)


def test_twin_gait_json_has_the_common_schema_and_motor_statistics(tmp_path):
    """The twin's gait JSON has the analytic model's entries (the same per-cycle, steady and total keys) and
    the motors' statistics on top, and its numbers are those of the series the run writes, recomputed here:
    per cycle the displacement in the central link's frame at the cycle's start and the rotation, the totals
    of 6 cycles of 2 s (the fewest steady ones); each joint's tracking error and each motor's voltage and
    current, RMS and largest; the voltage inside the 6 V supply."""
    import json

    from purcell_twin import cli

    gait = ["gait", "--cycles", "6", "--period", "2"]
    assert (
        cli.main([*gait, "--plant", "twin", "--json", str(tmp_path / "twin.json"), "--out", str(tmp_path / "t")]) == 0
    )
    assert cli.main([*gait, "--plant", "analytic", "--json", str(tmp_path / "analytic.json")]) == 0
    twin, analytic = (json.loads((tmp_path / f"{p}.json").read_text()) for p in ("twin", "analytic"))
    assert set(analytic) - {"regime"} <= set(twin) and set(twin) - set(analytic) == {
        "hydro_model",
        "joint_tracking",
        "motors",
    }
    for key in ("steady", "total"):
        assert set(twin[key]) == set(analytic[key])
    assert (
        [set(row) for row in twin["per_cycle"]]
        == [set(row) for row in analytic["per_cycle"]]
        == [{"dx_m", "dy_m", "dtheta_rad", "y_peak_to_peak_m"}] * 6
    )

    series = np.load(tmp_path / "t" / "series.npz")
    t, pose = series["t"], series["pose"]
    assert twin["sim_time_s"] == pytest.approx(12.0) and t[-1] == pytest.approx(12.0)
    for k, row in enumerate(twin["per_cycle"]):
        i0, i1 = np.argmin(np.abs(t - 2.0 * k)), np.argmin(np.abs(t - 2.0 * (k + 1)))
        c, s = np.cos(pose[i0, 2]), np.sin(pose[i0, 2])
        dx, dy = pose[i1, :2] - pose[i0, :2]
        assert (row["dx_m"], row["dy_m"]) == pytest.approx((c * dx + s * dy, -s * dx + c * dy), abs=1e-12)
        assert row["dtheta_rad"] == pytest.approx(pose[i1, 2] - pose[i0, 2], abs=1e-12)
    total = pose[-1] - pose[0]
    assert [twin["total"][k] for k in ("dx_m", "dy_m", "dtheta_rad")] == pytest.approx(total, abs=1e-12)
    error = series["alpha"] - series["alpha_ref"]
    np.testing.assert_allclose(twin["joint_tracking"]["rms_error_rad"], np.sqrt(np.mean(error**2, axis=0)))
    np.testing.assert_allclose(twin["joint_tracking"]["max_abs_error_rad"], np.max(np.abs(error), axis=0))
    for key, alpha in (("swept_rad", series["alpha"]), ("asked_rad", series["alpha_ref"])):
        np.testing.assert_allclose(twin["joint_tracking"][key], alpha.max(axis=0) - alpha.min(axis=0))
    motors = twin["motors"]
    assert motors["joints"] == ["rear", "front"]
    for name, unit in (("voltage", "v"), ("current", "a")):
        values = series[name]
        np.testing.assert_allclose(motors[f"rms_{name}_{unit}"], np.sqrt(np.mean(values**2, axis=0)))
        np.testing.assert_allclose(motors[f"max_abs_{name}_{unit}"], np.max(np.abs(values), axis=0))
    assert np.all(np.abs(series["voltage"]) <= 6.0) and min(motors["max_abs_voltage_v"]) > 0.5


def test_the_compiled_scene_states_the_fluid_of_its_hydro_model(prototype):
    """morison switches MuJoCo's fluid off in the model itself (no change after compilation); the native
    models keep the water's density and viscosity."""
    from twin.mjcf import compile_model

    for model, density in (("morison", 0.0), ("native", 1000.0), ("native_complete", 1000.0)):
        compiled = compile_model(config.apply(prototype, dotted={"hydro.model": model}))
        assert compiled.opt.density == density
        assert compiled.opt.viscosity == (0.0 if model == "morison" else 1e-3)


def test_building_the_links_in_the_other_order_changes_nothing(prototype, monkeypatch):
    """Every address is looked up by joint name: with the rear link added first (so the dof order of
    the two lateral joints swaps), a gait on the twin gives the same trajectory to round-off."""
    from controllers.gaits import gait_from_params
    from twin import mjcf
    from twin.twin_plant import TwinPlant

    gait = gait_from_params(prototype)
    runs = []
    for order in (("front", "rear"), ("rear", "front")):
        monkeypatch.setattr(mjcf, "LATERAL_BUILD_ORDER", order)
        plant = TwinPlant(prototype)
        runs.append((plant.model.joint("rear_joint").dofadr[0], plant.run_gait(gait, 1)))
    (dof_a, a), (dof_b, b) = runs
    assert dof_a != dof_b
    np.testing.assert_allclose(b.pose, a.pose, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.alpha, a.alpha, rtol=0, atol=1e-9)


@pytest.mark.parametrize("hydro", ["native", "native_complete", "morison"])
def test_the_compiled_loop_gives_the_python_references_trajectory(hydro):
    """Whole control periods compiled into one numba loop (encoders, PD, physics steps calling MuJoCo's C
    library, record; sim.loop = compiled, the default) against the Python loop over the bindings: the same
    operations in the same order, so the same record to the last bit: the PD holding a shape; a gait set
    away from the shape the swimmer is in (the PD's first error is not zero), advanced in pieces that do not
    fill the compiled batches; recorded every 3rd period; the motors' energies too."""
    from controllers.gaits import gait_from_params
    from twin.twin_plant import COMPILED_BATCH, TwinPlant

    runs = {}
    for loop in ("compiled", "python"):
        params = config.load(dotted={"hydro.model": hydro, "sim.loop": loop, "gait.period_s": 1.0})
        gait = gait_from_params(params)
        plant = TwinPlant(params)
        plant.reset(shape=gait.start)
        plant.advance(0.25, record_every=3)  # the PD holds the start
        held = plant.trajectory()
        plant.reset(shape=(0.0, 0.0))
        plant.set_reference(gait)
        for duration in (1.0, (COMPILED_BATCH + 7) * plant.control_period_s, 0.05):
            plant.advance(duration, record_every=3)
        runs[loop] = (held, plant.trajectory())
    for a, b in zip(runs["compiled"], runs["python"]):
        for series in ("t", "pose", "velocity", "alpha", "alpha_ref"):
            np.testing.assert_array_equal(getattr(a, series), getattr(b, series), err_msg=series)
        for series in ("voltage", "current", "electrical_energy_j", "positive_work_j"):
            np.testing.assert_array_equal(a.extra[series], b.extra[series], err_msg=series)
    assert len(runs["compiled"][1].t) > 100
    assert runs["compiled"][1].extra["electrical_energy_j"][-1].min() > 0  # the motors drew energy
