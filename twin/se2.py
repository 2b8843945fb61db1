"""Planar poses (x, y, theta): composition, relative pose and angle wrapping."""

from __future__ import annotations

import numpy as np


def wrap(angle):
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def in_frame(pose0, xy) -> np.ndarray:
    """World points (..., 2) expressed in the frame of pose0 = (x, y, theta)."""
    c, s = np.cos(pose0[2]), np.sin(pose0[2])
    d = np.asarray(xy) - pose0[:2]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def relative(pose0, pose) -> np.ndarray:
    """Pose(s) (..., 3) relative to pose0: body-frame displacement and rotation."""
    pose = np.asarray(pose, dtype=float)
    return np.concatenate([in_frame(pose0, pose[..., :2]), (pose[..., 2] - pose0[2])[..., None]], axis=-1)


def compose(pose0, delta) -> np.ndarray:
    """Pose(s) reached from pose0 by body-frame motion(s) delta (..., 3)."""
    delta = np.asarray(delta, dtype=float)
    c, s = np.cos(pose0[2]), np.sin(pose0[2])
    x = pose0[0] + c * delta[..., 0] - s * delta[..., 1]
    y = pose0[1] + s * delta[..., 0] + c * delta[..., 1]
    return np.stack([x, y, pose0[2] + delta[..., 2]], axis=-1)
