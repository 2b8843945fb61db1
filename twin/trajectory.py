"""A sampled run of either plant, and the per-cycle gait metrics of the common JSON schema."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TypedDict

import numpy as np

from twin.se2 import in_frame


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


class Steady(TypedDict):
    """The per-cycle means past the start from rest, and the cycles (1-based, inclusive) they are taken over."""

    dx_per_cycle_m: float
    dy_per_cycle_m: float
    dtheta_per_cycle_rad: float
    y_peak_to_peak_m: float
    cycles: list[int]


class Totals(TypedDict):
    """The whole run's displacement (m) and rotation (rad), world frame."""

    dx_m: float
    dy_m: float
    dtheta_rad: float


class GaitMetrics(TypedDict):
    """The gait JSON both plants share."""

    per_cycle: list[CycleRow]
    steady: Steady | None
    total: Totals
    swimmer_length_m: float
    sim_time_s: float
    wall_time_s: float


def per_cycle(traj: Trajectory) -> list[CycleRow]:
    """Displacement and rotation of each cycle in the central-link frame at the cycle's start, and the
    peak-to-peak of the lateral coordinate within the cycle in that frame."""
    rows: list[CycleRow] = []
    for k in range(traj.cycles):
        t0, t1 = k * traj.cycle_period_s, (k + 1) * traj.cycle_period_s
        i0 = int(np.argmin(np.abs(traj.t - t0)))
        i1 = int(np.argmin(np.abs(traj.t - t1)))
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


def steady(rows: list[CycleRow]) -> Steady | None:
    """The means over the second half of the cycles (past the start-up from rest) of the per-cycle rows:
    displacement (m) and rotation (rad) per cycle in the cycle's start frame, lateral peak-to-peak (m), and
    the cycles they are taken over (1-based, inclusive); None without a whole cycle."""
    if not rows:
        return None
    first = len(rows) // 2
    later = rows[first:]
    return {
        "dx_per_cycle_m": float(np.mean([c["dx_m"] for c in later])),
        "dy_per_cycle_m": float(np.mean([c["dy_m"] for c in later])),
        "dtheta_per_cycle_rad": float(np.mean([c["dtheta_rad"] for c in later])),
        "y_peak_to_peak_m": float(np.mean([c["y_peak_to_peak_m"] for c in later])),
        "cycles": [first + 1, len(rows)],
    }


def gait_summary(traj: Trajectory, swimmer_length_m: float) -> GaitMetrics:
    """The common gait JSON of both plants (per_cycle, steady, total, swimmer length, times)."""
    start, end = traj.pose[0], traj.pose[-1]
    rows = per_cycle(traj)
    return {
        "per_cycle": rows,
        "steady": steady(rows),
        "total": {
            "dx_m": float(end[0] - start[0]),
            "dy_m": float(end[1] - start[1]),
            "dtheta_rad": float(end[2] - start[2]),
        },
        "swimmer_length_m": swimmer_length_m,
        "sim_time_s": float(traj.t[-1] - traj.t[0]),
        "wall_time_s": traj.wall_time_s,
    }
