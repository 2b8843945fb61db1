"""Build the MJCF of the swimmer and its scene from the parameters with MjSpec; write models/ from it.

The robot (``purcell_swimmer.xml``) holds the bodies, joints, actuators and sensors; the scene
(``scene.xml``) includes it and adds the medium (density, viscosity, ``wind`` = the uniform current),
the integrator, the pool, lights and a top-down camera. At run time the same builder makes one
combined spec with the mesh assets in memory, so every parameter override reaches the compiled model.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from twin.mass_properties import (
    MOTOR_SIZE_M,
    float_mesh,
    float_part,
    housing_cover_z,
    housing_outer_mesh,
    motor_centres,
)
from twin.model_provenance import BLOCK, values_table
from twin.motor import motor_constants
from twin.params import Robot

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
ROBOT_FILE, SCENE_FILE, MESH_DIR, README = "purcell_swimmer.xml", "scene.xml", "assets", "README.md"
INTEGRATORS = {
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
}
POOL_DEPTH_M = 0.3
ROOT_JOINTS = ("root_x", "root_y", "root_yaw")  # the central link's pose (x, y, theta)
JOINTS = ("rear", "front")  # the lateral joints alpha1, alpha2; each joint and its actuator is "<name>_joint"
LATERAL_BUILD_ORDER = ("front", "rear")  # the order the links are added in; nothing may depend on it


class Addresses:
    """Where a compiled model keeps the swimmer's coordinates, looked up by joint and actuator name:
    ``q`` = (x, y, theta, alpha1, alpha2) in qpos, their velocities in qvel, and the two motors."""

    def __init__(self, model: mujoco.MjModel):
        names = [*ROOT_JOINTS, *(f"{j}_joint" for j in JOINTS)]
        self.qpos = np.array([model.joint(n).qposadr[0] for n in names])
        self.dof = np.array([model.joint(n).dofadr[0] for n in names])
        self.actuators = np.array([model.actuator(f"{j}_joint").id for j in JOINTS])

    @property
    def pose_qpos(self) -> np.ndarray:
        return self.qpos[:3]

    @property
    def pose_dof(self) -> np.ndarray:
        return self.dof[:3]

    @property
    def joint_qpos(self) -> np.ndarray:
        return self.qpos[3:]


BOX, MESH, ELLIPSOID = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_MESH, mujoco.mjtGeom.mjGEOM_ELLIPSOID
PLA_RGBA, FOAM_RGBA, HOUSING_RGBA = [0.9, 0.9, 0.85, 1], [1.0, 0.55, 0.1, 1], [0.2, 0.3, 0.4, 1]


def mesh_assets(p: Robot) -> dict[str, bytes]:
    """The float and housing meshes (trimesh), as OBJ text."""
    return {
        "float.obj": str(float_mesh(p).export(file_type="obj")).encode(),
        "housing.obj": str(housing_outer_mesh(p).export(file_type="obj")).encode(),
    }


def _defaults(spec: mujoco.MjSpec, p: Robot) -> None:
    main = spec.add_default("purcell", spec.default)
    main.geom.contype = main.geom.conaffinity = 0  # the swimmer's parts never collide
    main.geom.rgba = PLA_RGBA
    link = spec.add_default("link", main)
    link.geom.type = BOX
    link.geom.density = p.materials.pla_density_kg_m3
    link.geom.fluid_ellipsoid = 1
    joint = spec.add_default("lateral_joint", main)
    joint.joint.type = mujoco.mjtJoint.mjJNT_HINGE
    joint.joint.range = [-p.geometry.joint_limit_rad, p.geometry.joint_limit_rad]
    joint.joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    visual = spec.add_default("visual", main)
    visual.geom.group = 2
    visual.geom.fluid_ellipsoid = 0
    wetted = spec.add_default("wetted", main)
    wetted.geom.group = 3
    wetted.geom.rgba = [0.3, 0.6, 1.0, 0.3]


def _lateral_link(spec: mujoco.MjSpec, parent, name: str, length: float, p: Robot, side: float) -> None:
    """A lateral link: its body frame at the joint, x pointing outward along the link."""
    g = p.geometry
    body = parent.add_body(
        name=f"{name}_link", pos=[side * g.central_length_m / 2, 0, 0], quat=[1, 0, 0, 0] if side > 0 else [0, 0, 0, 1]
    )
    body.simple = False  # keep the off-diagonal mass-matrix entries the added mass writes into
    # both axes point so that a positive angle folds the arm toward the central link's +y side
    body.add_joint(name=f"{name}_joint", default=spec.find_default("lateral_joint"), axis=[0, 0, side])
    body.add_geom(
        name=f"{name}_link",
        default=spec.find_default("link"),
        pos=[length / 2, 0, 0],
        size=[length / 2, g.link_thickness_m / 2, g.link_height_m / 2],
    )
    body.add_site(name=f"{name}_centre", pos=[length / 2, 0, 0], size=[0.003, 0, 0])


def robot_spec(p: Robot) -> mujoco.MjSpec:
    """The swimmer alone: float with housing and markers, three PLA links, two dcmotors, sensors."""
    spec = mujoco.MjSpec()
    spec.modelname = "purcell_swimmer"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.meshdir = MESH_DIR
    _defaults(spec, p)
    for name in ("float", "housing"):
        spec.add_mesh(name=name, file=f"{name}.obj")
    g = p.geometry
    central = spec.worldbody.add_body(name="central_link", childclass="purcell")
    central.simple = False
    central.add_joint(name="root_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    central.add_joint(name="root_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
    central.add_joint(name="root_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1])
    central.add_geom(
        name="central_link",
        default=spec.find_default("link"),
        size=[g.central_length_m / 2, g.central_width_m / 2, g.central_height_m / 2],
    )
    for side, centre in zip(("rear", "front"), motor_centres(p)):
        central.add_geom(
            name=f"{side}_motor",
            type=BOX,
            size=np.array(MOTOR_SIZE_M) / 2,
            pos=centre,
            mass=p.motor.mass_kg,
            rgba=[0.6, 0.6, 0.65, 1],
        )
    central.add_site(name="central_centre", size=[0.003, 0, 0])
    _float_body(spec, central, p)
    links: dict[str, tuple[float, float]] = {"front": (g.front_length_m, +1.0), "rear": (g.rear_length_m, -1.0)}
    for name in LATERAL_BUILD_ORDER:
        length, sense = links[name]
        _lateral_link(spec, central, name, length, p, sense)
    _actuators_and_sensors(spec, p)
    return spec


def _float_body(spec: mujoco.MjSpec, central, p: Robot) -> None:
    part = float_part(p)
    body = central.add_body(name="float")
    body.simple = False
    body.explicitinertial = True
    body.mass = part.mass
    body.ipos = part.com
    i = part.inertia
    body.fullinertia = [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]
    visual = spec.find_default("visual")
    body.add_geom(name="float", default=visual, type=MESH, meshname="float", rgba=FOAM_RGBA)
    body.add_geom(name="housing", default=visual, type=MESH, meshname="housing", rgba=HOUSING_RGBA)
    f = p.float
    surface = p.geometry.central_height_m / 2 + f.draft_m
    body.add_geom(
        name="float_wetted",
        default=spec.find_default("wetted"),
        type=ELLIPSOID,
        pos=[0, 0, surface - f.draft_m / 2],
        size=[f.length_m / 2, f.width_m / 2, max(f.draft_m, 1e-4) / 2],
        fluid_ellipsoid=1 if p.hydro.float_drag and f.draft_m > 0 else 0,
    )
    cover = housing_cover_z(p)
    hx, hy = 0.4 * p.housing.length_m, 0.4 * p.housing.width_m
    for k, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -0.5))):  # asymmetric: a unique pose
        body.add_site(name=f"marker_{k}", pos=[sx * hx, sy * hy, cover], size=[0.004, 0, 0], rgba=[1, 1, 1, 1])
    body.add_site(name="mocap", pos=[0, 0, cover], size=[0.002, 0, 0])


def _actuators_and_sensors(spec: mujoco.MjSpec, p: Robot) -> None:
    m = p.motor
    k_nominal, resistance = motor_constants(m)
    for side, scale in (("front", m.front_motorconst_scale), ("rear", m.rear_motorconst_scale)):
        act = spec.add_actuator(name=f"{side}_joint", target=f"{side}_joint", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        k = k_nominal * scale
        act.set_to_dcmotor(motorconst=[k, k], resistance=resistance)
        act.gear = [m.gear_ratio, 0, 0, 0, 0, 0]
        act.armature = m.rotor_inertia_kgm2
        act.ctrlrange = [-m.voltage_v, m.voltage_v]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        spec.add_sensor(
            name=f"{side}_encoder",
            type=mujoco.mjtSensor.mjSENS_JOINTPOS,
            objname=f"{side}_joint",
            objtype=mujoco.mjtObj.mjOBJ_JOINT,
        )
    for kind, sensor in (("pos", mujoco.mjtSensor.mjSENS_FRAMEPOS), ("quat", mujoco.mjtSensor.mjSENS_FRAMEQUAT)):
        spec.add_sensor(name=f"float_{kind}", type=sensor, objname="mocap", objtype=mujoco.mjtObj.mjOBJ_SITE)


def medium(p: Robot) -> tuple[float, float, list[float]]:
    """MuJoCo's medium: its density (kg/m^3), viscosity (Pa s) and wind (the current, m/s, world frame);
    for ``morison`` MuJoCo's fluid is off (density and viscosity 0), every fluid force is the twin's own."""
    native = p.hydro.model != "morison"
    density = p.fluid.density_kg_m3 if native else 0.0
    viscosity = p.fluid.viscosity_pa_s if native else 0.0
    return density, viscosity, [p.fluid.current_x_mps, p.fluid.current_y_mps, 0.0]


def scene_spec(p: Robot, with_robot: bool) -> mujoco.MjSpec:
    """The pool and its medium; with the robot attached (run time) or without (for ``scene.xml``)."""
    spec = robot_spec(p) if with_robot else mujoco.MjSpec()
    spec.modelname = "purcell_scene"
    o = spec.option
    o.timestep = p.sim.timestep_s
    o.integrator = INTEGRATORS[p.sim.integrator]
    o.gravity = [0, 0, 0]  # weight balanced by buoyancy; the planar joints hold the depth anyway
    o.density, o.viscosity, o.wind = medium(p)
    spec.worldbody.add_light(name="sun", pos=[0, 0, 2], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    spec.worldbody.add_camera(name="top", pos=[0, 0, 1.6])
    spec.worldbody.add_geom(
        name="pool_floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[2, 2, 0.05],
        pos=[0, 0, -POOL_DEPTH_M],
        rgba=[0.55, 0.75, 0.85, 1],
        contype=0,
        conaffinity=0,
    )
    return spec


def compile_model(p: Robot) -> mujoco.MjModel:
    """The compiled scene with the robot, built from ``p`` (mesh assets in memory)."""
    spec = scene_spec(p, with_robot=True)
    spec.assets = mesh_assets(p)
    return spec.compile()


def model_files(p: Robot) -> dict[str, str]:
    """Relative path -> text of every file under models/ that the generator owns."""
    robot = robot_spec(p)
    robot.assets = mesh_assets(p)
    scene = scene_spec(p, with_robot=False).to_xml()
    head, _, rest = scene.partition("\n")
    scene = f'{head}\n  <include file="{ROBOT_FILE}"/>\n{rest}'
    files = {ROBOT_FILE: robot.to_xml(), SCENE_FILE: scene}
    files.update({f"{MESH_DIR}/{name}": data.decode() for name, data in mesh_assets(p).items()})
    files[README] = _with_values_table((MODELS_DIR / README).read_text(), values_table(p))
    return files


def _with_values_table(readme: str, table: str) -> str:
    """models/README.md with its generated block (between the ``values`` markers) made anew."""
    start, end = f"<!-- {BLOCK}:start -->", f"<!-- {BLOCK}:end -->"
    head, _, rest = readme.partition(start)
    _, _, tail = rest.partition(end)
    return f"{head}{start}\n{table}\n{end}{tail}"


def write_models(p: Robot, directory: Path = MODELS_DIR) -> list[Path]:
    """Write the generated model files; returns their paths."""
    written = []
    for rel, text in model_files(p).items():
        path = directory / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        written.append(path)
    return written
