"""The shapes a gait may command: the mechanism's joint range less the links' zero offsets, and the checks
of a gait's corners and amplitude against it (from the parameters alone)."""

from __future__ import annotations

import numpy as np

from twin.errors import ConfigError


def commandable_limit(params) -> float:
    """The largest joint command (rad) that keeps both true joint angles inside the mechanism's range."""
    g = params.geometry
    return g.joint_limit_rad - max(abs(g.rear_joint_zero_rad), abs(g.front_joint_zero_rad))


def check_gait_shape(kind: str, amplitude_rad: float, corners, ellipse_ratio: float, limit_rad: float) -> None:
    """Refuse a polygon with fewer than three distinct corners or two equal consecutive ones, and any gait
    whose largest |alpha| (rad) passes ``limit_rad``; one line naming the field."""
    if kind == "polygon":
        pts = np.asarray(corners, dtype=float).reshape(-1, 2) if len(corners) else np.zeros((0, 2))
        distinct = {tuple(np.round(p, 12)) for p in pts}
        if len(distinct) < 3:
            raise ConfigError(f"gait.corners: a polygon gait needs at least 3 distinct corners, got {len(distinct)}")
        if np.any(np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1) == 0):
            raise ConfigError("gait.corners: two consecutive corners are equal")
        peak = float(np.max(np.abs(pts)))
    elif kind == "circle":
        peak = amplitude_rad * max(1.0, ellipse_ratio)
    else:  # square and bisquare reach +-A on both joints
        peak = amplitude_rad
    if peak > limit_rad + 1e-12:
        field = "gait.corners" if kind == "polygon" else "gait.amplitude_rad"
        raise ConfigError(
            f"{field}: the gait reaches |alpha| = {peak:.4f} rad, beyond the joint range "
            f"+-{limit_rad:.4f} rad (geometry.joint_limit_rad less the joint zero offsets)"
        )
