"""The MJCF files: generated from the parameters, loadable, named, counted, and with the parameters' masses."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from twin import mjcf
from twin.mass_properties import planar_bodies
from twin.mjcf import MODELS_DIR
from twin.twin_plant import TwinPlant


def test_committed_files_match_the_generator(prototype):
    for rel, text in mjcf.model_files(prototype).items():
        assert (MODELS_DIR / rel).read_text() == text, f"models/{rel} is stale: run scripts/generate_models.py"


@pytest.mark.parametrize("name", ["purcell_swimmer.xml", "scene.xml"])
def test_files_load_and_step_ten_seconds_of_a_gait_without_warnings(name):
    model = mujoco.MjModel.from_xml_path(str(MODELS_DIR / name))
    data = mujoco.MjData(model)
    for k in range(10_000):
        t = k * model.opt.timestep
        data.ctrl[:] = 3.0 * np.sign(np.sin(2 * np.pi * t / 4.0 + np.array([0.0, np.pi / 2])))
        mujoco.mj_step(model, data)
    assert not any(w.number for w in data.warning), [w.number for w in data.warning]
    assert np.all(np.isfinite(data.qpos))


def test_golden_counts_and_names(prototype):
    model = mjcf.compile_model(prototype)
    assert (model.nbody, model.njnt, model.nq, model.nv, model.nu, model.nsensor) == (5, 5, 5, 5, 2, 4)
    assert [model.body(i).name for i in range(model.nbody)] == [
        "world",
        "central_link",
        "float",
        "front_link",
        "rear_link",
    ]
    assert [model.actuator(i).name for i in range(model.nu)] == ["front_joint", "rear_joint"]
    for kind, count in (
        ("body", model.nbody),
        ("jnt", model.njnt),
        ("geom", model.ngeom),
        ("site", model.nsite),
        ("actuator", model.nu),
        ("sensor", model.nsensor),
        ("mesh", model.nmesh),
    ):
        obj = getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper() if kind != 'jnt' else 'JOINT'}")
        for i in range(1 if kind == "body" else 0, count):
            assert mujoco.mj_id2name(model, obj, i), f"unnamed {kind} {i}"


def test_masses_and_inertias_equal_the_parameters(prototype):
    """MuJoCo's composite bodies equal trimesh's mass properties (the XML stores 6 significant digits)."""
    model = mjcf.compile_model(prototype)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    bodies = planar_bodies(prototype)
    ids = [model.body("central_link").id, model.body("float").id]  # the rigid central body
    mass = sum(model.body_mass[i] for i in ids)
    assert mass == pytest.approx(bodies.mass[0], rel=1e-5)
    # composite yaw inertia of the central body about its centre of mass
    com = sum(model.body_mass[i] * data.xipos[i] for i in ids) / mass
    izz = 0.0
    for i in ids:
        inertia = data.ximat[i].reshape(3, 3) @ np.diag(model.body_inertia[i]) @ data.ximat[i].reshape(3, 3).T
        r = data.xipos[i] - com
        izz += inertia[2, 2] + model.body_mass[i] * (r[0] ** 2 + r[1] ** 2)
    assert izz == pytest.approx(bodies.inertia_zz[0], rel=1e-5)
    np.testing.assert_allclose(com[:2], bodies.com[0], atol=1e-8)
    for j, name in ((1, "rear_link"), (2, "front_link")):
        assert model.body_mass[model.body(name).id] == pytest.approx(bodies.mass[j], rel=1e-9)
        assert model.body_inertia[model.body(name).id][2] == pytest.approx(bodies.inertia_zz[j], rel=1e-9)


def test_buoyancy_balances_the_weight(prototype):
    """With the default draft the displaced water carries the swimmer to within 5 %."""
    from twin.mass_properties import displaced_mass

    assert displaced_mass(prototype) == pytest.approx(planar_bodies(prototype).mass.sum(), rel=0.05)


def test_twin_and_analytic_kinematics_agree(prototype):
    """The planar kinematics used for the fluid loads put every element where MuJoCo has its geom."""
    from twin.coefficients import ELEMENT_BODY
    from twin.hydro import FLUID_GEOMS
    from twin.mjcf import Addresses
    from twin.planar import point_kinematics

    plant = TwinPlant(prototype)
    d = plant.data
    q_qpos = Addresses(plant.model).qpos
    d.qpos[q_qpos] = [0.1, -0.2, 0.7, -0.9, 0.4]  # x, y, theta, rear, front
    mujoco.mj_forward(plant.model, d)
    pos, heading, *_ = point_kinematics(
        d.qpos[q_qpos], np.zeros(5), plant.hook.half, ELEMENT_BODY.astype(np.int64), np.zeros((4, 2))
    )
    for e, geom in enumerate(FLUID_GEOMS):
        np.testing.assert_allclose(pos[e], d.geom_xpos[plant.model.geom(geom).id][:2], atol=1e-12)
        xaxis = d.geom_xmat[plant.model.geom(geom).id].reshape(3, 3)[:2, 0]
        np.testing.assert_allclose(abs(xaxis @ [np.cos(heading[e]), np.sin(heading[e])]), 1.0, atol=1e-12)


def test_the_float_body_matches_closed_forms(prototype):
    """The float body (foam, hollow housing shell, its off-centre contents) against closed forms, not
    against the trimesh code that builds it: the foam is trimesh's 48-gon scaled to the ellipse (area
    (n/2) sin(2 pi/n) a b; polar moment of the unit n-gon n sin(2 pi/n)(2 + cos(2 pi/n))/12, half about
    each axis), the shell is outer box minus inner box, the contents a solid box; parallel axes."""
    from twin.mass_properties import float_part

    p, g, f, h = prototype, prototype.geometry, prototype.float, prototype.housing
    n, a, b = 48, f.length_m / 2, f.width_m / 2
    theta = 2 * np.pi / n
    foam_m = p.materials.float_density_kg_m3 * f.height_m * n / 2 * np.sin(theta) * a * b
    polar_unit = n * np.sin(theta) * (2 + np.cos(theta)) / 12
    foam_izz = p.materials.float_density_kg_m3 * f.height_m * a * b * (a**2 + b**2) * polar_unit / 2
    outer = (h.length_m, h.width_m, h.height_m)
    inner = tuple(x - 2 * h.wall_m for x in outer)
    rho = p.materials.pla_density_kg_m3
    shell_m = rho * (np.prod(outer) - np.prod(inner))
    shell_izz = (
        rho / 12 * (np.prod(outer) * (outer[0] ** 2 + outer[1] ** 2) - np.prod(inner) * (inner[0] ** 2 + inner[1] ** 2))
    )
    contents_izz = h.contents_mass_kg / 12 * (inner[0] ** 2 + inner[1] ** 2)
    masses = np.array([foam_m, shell_m, h.contents_mass_kg])
    xy = np.array([[0.0, 0.0], [0.0, 0.0], [h.contents_offset_x_m, h.contents_offset_y_m]])
    com = masses @ xy / masses.sum()
    izz = foam_izz + shell_izz + contents_izz + np.sum(masses * np.sum((xy - com) ** 2, axis=1))
    part = float_part(p)
    assert part.mass == pytest.approx(masses.sum(), rel=1e-9)
    np.testing.assert_allclose(part.com[:2], com, atol=1e-12)
    assert part.inertia[2, 2] == pytest.approx(izz, rel=1e-9)
    z_foam = g.central_height_m / 2 + f.height_m / 2
    assert part.com[2] > z_foam  # the housing sits on top of the foam
