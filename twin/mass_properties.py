"""Shapes and mass properties of every part, computed with trimesh, and the planar bodies built from them.

Frame: the central link's frame, origin at its centre, x along the chain (toward the front joint), z up.
The central link is immersed; the float sits on top of it, and the housing on top of the float.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import trimesh

from twin.params import Robot

MOTOR_SIZE_M = (0.010, 0.012, 0.026)  # Pololu micro metal gearmotor body, shaft vertical (datasheet)


@dataclass(frozen=True)
class Part:
    """A rigid part: mass (kg), centre of mass (m) and inertia about it (kg m^2), in the central-link frame."""

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # 3x3 about com


def _part(name: str, mesh: trimesh.Trimesh, density: float) -> Part:
    mesh = mesh.copy()
    mesh.density = density
    assert mesh.is_watertight, name
    return Part(name, float(mesh.mass), np.array(mesh.center_mass), np.array(mesh.moment_inertia))


def _about_origin(p: Part) -> np.ndarray:
    r = p.com
    return p.inertia + p.mass * (r @ r * np.eye(3) - np.outer(r, r))


def combine(name: str, parts: list[Part], signs: list[float] | None = None) -> Part:
    """Rigid union (sign +1) or removal (sign -1, for hollow shells) of parts, by the parallel-axis theorem."""
    signs = signs or [1.0] * len(parts)
    mass = float(sum(s * p.mass for s, p in zip(signs, parts)))
    com = np.sum([s * p.mass * p.com for s, p in zip(signs, parts)], axis=0) / mass
    inertia_o = np.sum([s * _about_origin(p) for s, p in zip(signs, parts)], axis=0)
    inertia = inertia_o - mass * (com @ com * np.eye(3) - np.outer(com, com))
    return Part(name, mass, com, inertia)


def _box(extents, centre) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(centre))


def float_mesh(p: Robot) -> trimesh.Trimesh:
    """Elliptic-cylinder float, its bottom on the central link's top face."""
    f = p.float
    mesh = trimesh.creation.cylinder(radius=1.0, height=f.height_m, sections=48)
    mesh.apply_scale([f.length_m / 2, f.width_m / 2, 1.0])
    mesh.apply_translation([0, 0, p.geometry.central_height_m / 2 + f.height_m / 2])
    return mesh


def housing_outer_mesh(p: Robot) -> trimesh.Trimesh:
    """Outer surface of the sealed housing, standing on the float."""
    h = p.housing
    z = p.geometry.central_height_m / 2 + p.float.height_m + h.height_m / 2
    return _box([h.length_m, h.width_m, h.height_m], [0, 0, z])


def housing_cover_z(p: Robot) -> float:
    """Height of the housing cover (where the motion-capture markers sit), m."""
    return p.geometry.central_height_m / 2 + p.float.height_m + p.housing.height_m


def float_part(p: Robot) -> Part:
    """Float, housing shell and its contents: the mass carried by the MJCF ``float`` body."""
    h = p.housing
    outer = housing_outer_mesh(p)
    centre = outer.bounds.mean(axis=0)
    inner_ext = [h.length_m - 2 * h.wall_m, h.width_m - 2 * h.wall_m, h.height_m - 2 * h.wall_m]
    inner = _box(inner_ext, centre)
    shell = combine(
        "housing_shell",
        [_part("o", outer, p.materials.pla_density_kg_m3), _part("i", inner, p.materials.pla_density_kg_m3)],
        [1.0, -1.0],
    )
    contents_centre = centre + [h.contents_offset_x_m, h.contents_offset_y_m, 0.0]
    contents_mesh = _box(inner_ext, contents_centre)
    contents = (
        _part("contents", contents_mesh, h.contents_mass_kg / contents_mesh.volume) if h.contents_mass_kg > 0 else None
    )
    foam = _part("float", float_mesh(p), p.materials.float_density_kg_m3)
    return combine("float", [foam, shell] + ([contents] if contents else []))


def link_part(name: str, length: float, thickness: float, height: float, density: float) -> Part:
    """A rectangular PLA link centred at the origin of its own frame, long axis x."""
    return _part(name, _box([length, thickness, height], [0, 0, 0]), density)


def motor_centres(p: Robot) -> list[np.ndarray]:
    """Centres of the two gearmotors inside the central link (rear first)."""
    x = p.geometry.central_length_m / 2 - MOTOR_SIZE_M[0] / 2
    return [np.array([-x, 0.0, 0.0]), np.array([x, 0.0, 0.0])]


@dataclass(frozen=True)
class PlanarBodies:
    """Planar mass properties of the three moving bodies: central (with float), rear, front."""

    mass: np.ndarray  # (3,) kg
    com: np.ndarray  # (3, 2) m, in each body's frame
    inertia_zz: np.ndarray  # (3,) kg m^2 about the body's centre of mass


def central_link_parts(p: Robot) -> list[Part]:
    """The central link box and its two motors."""
    g = p.geometry
    box = link_part(
        "central_link", g.central_length_m, g.central_width_m, g.central_height_m, p.materials.pla_density_kg_m3
    )
    motors = (
        [
            _part(f"motor{i}", _box(MOTOR_SIZE_M, c), p.motor.mass_kg / float(np.prod(MOTOR_SIZE_M)))
            for i, c in enumerate(motor_centres(p))
        ]
        if p.motor.mass_kg > 0
        else []
    )
    return [box] + motors


@lru_cache(maxsize=64)
def planar_bodies(p: Robot) -> PlanarBodies:
    """Mass, planar centre of mass and yaw inertia of the central body (link, motors, float, housing)
    and of the two lateral links, as MuJoCo composes them from the MJCF."""
    g = p.geometry
    central = combine("central", central_link_parts(p) + [float_part(p)])
    rear = link_part("rear", g.rear_length_m, g.link_thickness_m, g.link_height_m, p.materials.pla_density_kg_m3)
    front = link_part("front", g.front_length_m, g.link_thickness_m, g.link_height_m, p.materials.pla_density_kg_m3)
    parts = [central, rear, front]
    return PlanarBodies(
        mass=np.array([q.mass for q in parts]),
        com=np.array([q.com[:2] for q in parts]),
        inertia_zz=np.array([q.inertia[2, 2] for q in parts]),
    )


def displaced_mass(p: Robot) -> float:
    """Mass of water displaced by the immersed links and the float's draft, kg (buoyancy check)."""
    g = p.geometry
    links = (
        g.central_length_m * g.central_width_m * g.central_height_m
        + (g.front_length_m + g.rear_length_m) * g.link_thickness_m * g.link_height_m
    )
    float_area = np.pi * p.float.length_m * p.float.width_m / 4
    return p.fluid.density_kg_m3 * (links + float_area * p.float.draft_m)
