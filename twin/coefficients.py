"""Per-element hydrodynamic coefficients (docs/design.md §2.5), derived once from the parameters.

Elements, in this order: the central link, the rear link, the front link (each centred on its body),
and the float's immersed part (on the central body: drag and added mass). Link-frame axes: t along the
link, n across it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import integrate

from twin.params import Robot
from twin.planar import COEFFICIENTS

ELEMENTS = ("central", "rear", "front", "float")
ELEMENT_BODY = np.array([0, 1, 2, 0])  # body index: 0 central, 1 rear, 2 front


@dataclass(frozen=True)
class ElementCoefficients:
    """The coefficient table (9, 4): a row per coefficient, in the order of ``COEFFICIENTS`` (the fields of
    twin.params.LinkCoefficients, in their units), a column per element; ``co.mu_n`` is a row by name."""

    table: np.ndarray

    def __getattr__(self, name: str) -> np.ndarray:
        if name in COEFFICIENTS:
            return self.table[COEFFICIENTS.index(name)]
        raise AttributeError(name)

    def as_dict(self) -> dict:
        """Element name -> coefficient name -> value."""
        return {
            name: {c: float(self.table[k, i]) for k, c in enumerate(COEFFICIENTS)} for i, name in enumerate(ELEMENTS)
        }


def rft_xi_parallel(viscosity: float, length: float, height: float, thickness: float) -> float:
    """Slender-body tangential resistance per unit length, 2 pi mu / ln(L / r), N s/m^2, with r the radius
    of the circle of equal cross-section area (Cox); the logarithm is floored at 1 for stubby bodies."""
    r_eq = math.sqrt(height * thickness / math.pi)
    return 2 * math.pi * viscosity / max(math.log(length / r_eq), 1.0)


def xi_parallel(p: Robot, length: float, height: float, thickness: float) -> float:
    """The tangential resistance per unit length of a link (N s/m^2): its own slender-body value, or with
    ``hydro.viscous_resistance = uniform`` the one value of the classic Purcell swimmer, that of a rod as
    long as the whole swimmer with the lateral links' section."""
    g = p.geometry
    if p.hydro.viscous_resistance == "uniform":
        whole = g.central_length_m + g.rear_length_m + g.front_length_m
        return rft_xi_parallel(p.fluid.viscosity_pa_s, whole, g.link_height_m, g.link_thickness_m)
    return rft_xi_parallel(p.fluid.viscosity_pa_s, length, height, thickness)


def link_coefficients(p: Robot, length: float, height: float, thickness: float) -> dict:
    """Coefficients of a rectangular link of immersed height ``height`` (2a) and thickness (2b)."""
    h = p.hydro
    rho = p.fluid.density_kg_m3
    a, b, half = height / 2, thickness / 2, length / 2
    xi = xi_parallel(p, length, height, thickness)
    mu_n = rho * math.pi * h.C_A * a**2 * length
    return dict(
        c_t=0.5 * rho * math.pi * h.C_f * (a + b) / 2 * length,
        c_n=0.5 * rho * h.C_D * 2 * a * length,
        c_t_lin=xi * length,
        c_n_lin=2 * xi * length,  # xi_perp = 2 xi_par (slender body)
        mu_t=0.0,
        mu_n=mu_n,
        lambda1=(
            mu_n * length**2 / 12
            if h.added_inertia == "strip"
            else rho * math.pi * h.C_M * (a**2 - b**2) ** 2 * half**3 / 12
        ),
        lambda2=2 * xi * length**3 / 12,
        lambda3=(
            rho * h.C_D * height * length**4 / 64
            if h.rotational_drag == "pressure"
            else rho * math.pi * h.C_f * (a + b) * half**4 / 8
        ),
    )


def lamb_ellipsoid(a: float, b: float, c: float, density: float) -> tuple[float, float, float]:
    """Added masses along x and y (kg) and added moment of inertia about z (kg m^2) of an ellipsoid of
    semi-axes a, b, c (m) in unbounded ideal fluid (Lamb, Hydrodynamics, section 373 and 374)."""

    def shape_integral(axis: float) -> float:
        def integrand(s: float) -> float:
            return 1.0 / ((axis**2 + s) * math.sqrt((a**2 + s) * (b**2 + s) * (c**2 + s)))

        return a * b * c * integrate.quad(integrand, 0.0, math.inf)[0]

    alpha0, beta0 = shape_integral(a), shape_integral(b)
    volume = 4 / 3 * math.pi * a * b * c
    m_x = density * volume * alpha0 / (2 - alpha0)
    m_y = density * volume * beta0 / (2 - beta0)
    spread = a**2 - b**2
    denominator = 2 * spread + (a**2 + b**2) * (alpha0 - beta0)
    i_z = density * volume / 5 * spread**2 * (beta0 - alpha0) / denominator if spread else 0.0
    return m_x, m_y, i_z


def float_added_mass(p: Robot) -> tuple[float, float, float]:
    """Added mass along and across the float (kg) and added yaw inertia (kg m^2) of its immersed part: half
    of its double body (the part mirrored in the free surface, a rigid lid at the swimmer's Froude number)
    in unbounded fluid. ``strip``: strips of a plate of depth 2 draft, rho pi draft^2 / 2 per unit length
    (in the plane of the motion the float's section does not matter), rotated by both axes' strips;
    ``ellipsoid``: Lamb's ellipsoid of semi-axes (length/2, width/2, draft)."""
    f, rho, model = p.float, p.fluid.density_kg_m3, p.hydro.float_added_mass
    if model == "none" or f.draft_m == 0:
        return 0.0, 0.0, 0.0
    if model == "ellipsoid":
        m_along, m_across, i_yaw = lamb_ellipsoid(f.length_m / 2, f.width_m / 2, f.draft_m, rho)
        return m_along / 2, m_across / 2, i_yaw / 2
    per_length = rho * math.pi * f.draft_m**2 / 2
    return per_length * f.width_m, per_length * f.length_m, per_length * (f.length_m**3 + f.width_m**3) / 12


def float_coefficients(p: Robot) -> dict:
    """The float's immersed part (a bluff block of depth ``draft``): quadratic drag, if ``hydro.float_drag``,
    and the added mass of ``hydro.float_added_mass``."""
    f, rho = p.float, p.fluid.density_kg_m3
    drag = 1.0 if p.hydro.float_drag else 0.0
    mu_t, mu_n, lambda1 = float_added_mass(p)
    return dict(
        c_t=drag * 0.5 * rho * f.C_D * f.draft_m * f.width_m,
        c_n=drag * 0.5 * rho * f.C_D * f.draft_m * f.length_m,
        c_t_lin=0.0,
        c_n_lin=0.0,
        mu_t=mu_t,
        mu_n=mu_n,
        lambda1=lambda1,
        lambda2=0.0,
        lambda3=drag * rho * f.C_D * f.draft_m * f.length_m**4 / 64,
    )


_SWITCHES = {
    "linear_drag": ("c_t_lin", "c_n_lin", "lambda2"),
    "quadratic_drag": ("c_t", "c_n", "lambda3"),
    "added_mass": ("mu_t", "mu_n", "lambda1"),
}


@lru_cache(maxsize=64)
def element_coefficients(p: Robot) -> ElementCoefficients:
    """Derived coefficients, then the per-link values given directly, then the on/off switches."""
    g, h = p.geometry, p.hydro
    rows = [
        link_coefficients(p, g.central_length_m, g.central_height_m, g.central_width_m),
        link_coefficients(p, g.rear_length_m, g.link_height_m, g.link_thickness_m),
        link_coefficients(p, g.front_length_m, g.link_height_m, g.link_thickness_m),
        float_coefficients(p),
    ]
    for row, given in zip(rows, (h.central, h.rear, h.front, h.float)):
        row.update({k: v for k, v in dataclasses.asdict(given).items() if v is not None})
    for switch, names in _SWITCHES.items():
        if not getattr(h, switch):
            for row in rows:
                row.update(dict.fromkeys(names, 0.0))
    return ElementCoefficients(np.array([[row[c] for row in rows] for c in COEFFICIENTS]))
