"""A sampled run of either plant, and the per-cycle gait metrics of the common JSON schema."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TypedDict

import numpy as np

from twin.se2 import in_frame

STANDARD_GRAVITY_M_S2 = 9.80665  # g of the cost of transport E / (m g d)
NO_HEADWAY = "the swimmer made no headway over the steady cycles, so it has no cost of transport"
# A run is steady when its last STEADY_CYCLES cycles agree: their distances (chords, m) within STEADY_TOLERANCE of
# their mean, and their turns (rad) too, each with a floor (1 mm, 0.05 rad per cycle) below which a cycle hardly
# moves or turns and a relative spread means nothing. 5 % is the paper's Figure 8 read to its text's two digits;
# a steady run's last cycles agree far closer (the follower's square on the twin: 1e-4 after ten cycles)
STEADY_CYCLES = 3
STEADY_TOLERANCE = 0.05
STEADY_FLOOR_M = 1e-3
STEADY_FLOOR_RAD = 0.05


@dataclass
class Trajectory:
    """Samples of the central link's pose (x, y, theta) and the joint angles (alpha1, alpha2)."""

    t: np.ndarray  # (N,) s
    pose: np.ndarray  # (N, 3) m, m, rad (world frame; theta unwrapped)
    velocity: np.ndarray  # (N, 3) m/s, m/s, rad/s
    alpha: np.ndarray  # (N, 2) rad, true joint angles
    alpha_ref: np.ndarray  # (N, 2) rad, references
    cycle_period_s: float
    cycles: int
    wall_time_s: float
    extra: dict = field(default_factory=dict)  # plant-specific series, e.g. motor voltage and current

    def until(self, t_end_s: float) -> Trajectory:
        """The samples up to ``t_end_s`` (the end of the last whole cycle of a stopped run)."""
        keep = self.t <= t_end_s + 1e-9
        extra = {
            k: v[keep] if isinstance(v, np.ndarray) and len(v) == len(self.t) else v for k, v in self.extra.items()
        }
        return replace(
            self,
            t=self.t[keep],
            pose=self.pose[keep],
            velocity=self.velocity[keep],
            alpha=self.alpha[keep],
            alpha_ref=self.alpha_ref[keep],
            extra=extra,
        )


class CycleRow(TypedDict):
    """One gait cycle in the central link's frame at its start: displacement (m), rotation (rad), lateral
    peak-to-peak (m)."""

    dx_m: float
    dy_m: float
    dtheta_rad: float
    y_peak_to_peak_m: float


class SteadyMeans(TypedDict):
    """The per-cycle means past the start from rest, and the cycles (1-based, inclusive) they are taken over."""

    dx_per_cycle_m: float
    dy_per_cycle_m: float
    dtheta_per_cycle_rad: float
    y_peak_to_peak_m: float
    cycles: list[int]


class Transport(TypedDict):
    """Over the steady cycles: the mean speed (each cycle's chord over its period, m/s), the distance (the
    chords' sum, m), the electrical energy both motors drew (J, none regenerated), and the costs of transport
    E / (m g d) of that energy and of the joints' positive mechanical work (dimensionless); the energy
    figures are None where ``energy_reason`` says why."""

    speed_mps: float
    distance_m: float
    electrical_energy_j: float | None
    cost_of_transport: float | None
    mechanical_cost_of_transport: float | None
    energy_reason: str | None


class Steady(SteadyMeans, Transport):
    """The steady cycles of the gait JSON: the per-cycle means and the transport over them."""


class Totals(TypedDict):
    """The whole run's displacement (m) and rotation (rad), world frame."""

    dx_m: float
    dy_m: float
    dtheta_rad: float


class GaitMetrics(TypedDict):
    """The gait JSON both plants share."""

    per_cycle: list[CycleRow]
    steady: Steady | None
    steady_reason: str | None  # why ``steady`` is None: too few cycles, or the last cycles still disagree
    total: Totals
    swimmer_length_m: float
    total_mass_kg: float
    sim_time_s: float
    wall_time_s: float


def cycle_samples(traj: Trajectory) -> list[tuple[int, int]]:
    """Each whole cycle's first and last sample: the samples nearest its start and end."""
    bounds = []
    for k in range(traj.cycles):
        t0, t1 = k * traj.cycle_period_s, (k + 1) * traj.cycle_period_s
        bounds.append((int(np.argmin(np.abs(traj.t - t0))), int(np.argmin(np.abs(traj.t - t1)))))
    return bounds


def first_steady(cycles: int) -> int:
    """The first steady cycle (0-based) of ``cycles``: the second half, past the start-up from rest."""
    return cycles // 2


def per_cycle(traj: Trajectory) -> list[CycleRow]:
    """Displacement and rotation of each cycle in the central-link frame at the cycle's start, and the
    peak-to-peak of the lateral coordinate within the cycle in that frame."""
    rows: list[CycleRow] = []
    for i0, i1 in cycle_samples(traj):
        start = traj.pose[i0]
        local = in_frame(start, traj.pose[i0 : i1 + 1, :2])
        dx, dy = local[-1]
        rows.append(
            {
                "dx_m": float(dx),
                "dy_m": float(dy),
                "dtheta_rad": float(traj.pose[i1, 2] - start[2]),
                "y_peak_to_peak_m": float(np.ptp(local[:, 1])),
            }
        )
    return rows


def steady(rows: list[CycleRow]) -> SteadyMeans | None:
    """The means over the second half of the cycles (past the start-up from rest) of the per-cycle rows:
    displacement (m) and rotation (rad) per cycle in the cycle's start frame, lateral peak-to-peak (m), and
    the cycles they are taken over (1-based, inclusive); None without a whole cycle."""
    if not rows:
        return None
    first = first_steady(len(rows))
    later = rows[first:]
    return {
        "dx_per_cycle_m": float(np.mean([c["dx_m"] for c in later])),
        "dy_per_cycle_m": float(np.mean([c["dy_m"] for c in later])),
        "dtheta_per_cycle_rad": float(np.mean([c["dtheta_rad"] for c in later])),
        "y_peak_to_peak_m": float(np.mean([c["y_peak_to_peak_m"] for c in later])),
        "cycles": [first + 1, len(rows)],
    }


def unsteadiness(rows: list[CycleRow]) -> str | None:
    """Why the run is not steady (too few cycles, or its last STEADY_CYCLES cycles' distances or turns spread
    beyond STEADY_TOLERANCE of their mean), else None."""
    if len(rows) < STEADY_CYCLES:
        return f"not steady: {len(rows)} whole cycle(s), and steadiness is judged on the last {STEADY_CYCLES}"
    last = rows[-STEADY_CYCLES:]
    for what, values, floor, unit in (
        ("distances", [float(np.hypot(c["dx_m"], c["dy_m"])) for c in last], STEADY_FLOOR_M, "m"),
        ("turns", [c["dtheta_rad"] for c in last], STEADY_FLOOR_RAD, "rad"),
    ):
        spread, scale = float(np.ptp(values)), max(abs(float(np.mean(values))), floor)
        if spread > STEADY_TOLERANCE * scale:
            shown = ", ".join(f"{v:.4g}" for v in values)
            return (
                f"not steady: the last {STEADY_CYCLES} cycles' {what} ({shown} {unit}) spread {spread / scale:.1%} "
                f"of their mean, more than {STEADY_TOLERANCE:.0%}; run more cycles"
            )
    return None


def steady_energy(traj: Trajectory) -> tuple[float, float]:
    """The electrical energy both motors drew and their joints' positive mechanical work over the steady
    cycles, J: the differences of the record's cumulative series (``extra`` ``electrical_energy_j`` and
    ``positive_work_j``, twin.twin_plant) between the steady cycles' first and last samples."""
    bounds = cycle_samples(traj)
    i0, i1 = bounds[first_steady(len(bounds))][0], bounds[-1][1]
    electrical, work = traj.extra["electrical_energy_j"], traj.extra["positive_work_j"]
    return float(np.sum(electrical[i1] - electrical[i0])), float(np.sum(work[i1] - work[i0]))


def transport(
    rows: list[CycleRow],
    cycle_period_s: float,
    total_mass_kg: float,
    energy: tuple[float, float] | None,
    energy_reason: str | None,
) -> Transport:
    """Speed, distance and the costs of transport over the steady cycles of ``rows`` (at least one):
    ``energy`` = (electrical, positive mechanical) J over those cycles (:func:`steady_energy`), or None and
    ``energy_reason`` why the plant has none. Without headway the costs are None (their reason says so)."""
    chords = [float(np.hypot(c["dx_m"], c["dy_m"])) for c in rows[first_steady(len(rows)) :]]
    distance = float(np.sum(chords))
    costs: tuple[float | None, float | None] = (None, None)
    if energy is not None:
        if distance > 0:
            electrical, work = energy
            weight_distance = total_mass_kg * STANDARD_GRAVITY_M_S2 * distance  # m g d, J
            costs = (electrical / weight_distance, work / weight_distance)
        else:
            energy_reason = NO_HEADWAY
    return {
        "speed_mps": float(np.mean(chords)) / cycle_period_s,
        "distance_m": distance,
        "electrical_energy_j": None if energy is None else energy[0],
        "cost_of_transport": costs[0],
        "mechanical_cost_of_transport": costs[1],
        "energy_reason": energy_reason,
    }


def gait_summary(
    traj: Trajectory, swimmer_length_m: float, total_mass_kg: float, energy_reason: str | None
) -> GaitMetrics:
    """The common gait JSON of both plants (per_cycle, steady, total, the swimmer's length and mass, times);
    ``steady`` is None, with ``steady_reason``, unless the run is steady (:func:`unsteadiness`).
    ``energy_reason``: None where the run's record holds the motors' energies (the twin's: its steady block
    gives them), else why the plant has none (the steady block's energy figures are None and say so)."""
    start, end = traj.pose[0], traj.pose[-1]
    rows = per_cycle(traj)
    reason = unsteadiness(rows)
    means = None if reason is not None else steady(rows)
    energy = steady_energy(traj) if means is not None and energy_reason is None else None
    cycles: Steady | None = (
        None
        if means is None
        else {**means, **transport(rows, traj.cycle_period_s, total_mass_kg, energy, energy_reason)}
    )
    return {
        "per_cycle": rows,
        "steady": cycles,
        "steady_reason": reason,
        "total": {
            "dx_m": float(end[0] - start[0]),
            "dy_m": float(end[1] - start[1]),
            "dtheta_rad": float(end[2] - start[2]),
        },
        "swimmer_length_m": swimmer_length_m,
        "total_mass_kg": total_mass_kg,
        "sim_time_s": float(traj.t[-1] - traj.t[0]),
        "wall_time_s": traj.wall_time_s,
    }
