"""Gaits: shape-space geometry, derivatives, traversal sense and joint-range checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.gaits import make_gait, parse_corners
from twin.errors import ConfigError

A = 0.6


@pytest.mark.parametrize("kind", ["square", "bisquare", "circle"])
@pytest.mark.parametrize("profile", ["linear", "smooth"])
def test_derivatives_are_consistent(kind, profile):
    """alpha_dot and alpha_ddot are the time derivatives of alpha (central differences away from corners)."""
    gait = make_gait(kind, A, 4.0, profile=profile)
    t = np.linspace(0.013, 7.9, 701)
    t = t[np.min(np.abs((t[:, None] % 4.0) - np.append(gait.breakpoints, 4.0)[None]), axis=1) > 1e-3]
    h = 1e-6
    a, ad, add = gait(t)
    assert a.shape == ad.shape == add.shape == (len(t), 2)
    np.testing.assert_allclose((gait(t + h)[0] - gait(t - h)[0]) / (2 * h), ad, atol=1e-6)
    np.testing.assert_allclose((gait(t + h)[1] - gait(t - h)[1]) / (2 * h), add, atol=1e-4)


def test_square_moves_one_joint_per_edge_and_is_periodic():
    gait = make_gait("square", A, 4.0)
    corners = gait(np.arange(5.0))[0]
    np.testing.assert_allclose(corners, [[A, A], [-A, A], [-A, -A], [A, -A], [A, A]])
    _, ad, _ = gait(np.array([0.5, 1.5, 2.5, 3.5]))
    assert np.all(np.sum(ad != 0, axis=1) == 1)


def test_clockwise_is_the_reverse_traversal():
    ccw, cw = make_gait("square", A, 4.0, "ccw"), make_gait("square", A, 4.0, "cw")
    t = np.linspace(0, 4, 41)
    np.testing.assert_allclose(cw(t)[0], ccw(4.0 - t)[0], atol=1e-12)


def test_bisquare_lobes_have_opposite_senses():
    gait = make_gait("bisquare", A, 8.0)
    a = gait(np.linspace(0, 8, 8001))[0]
    signed = 0.5 * np.sum(a[:-1, 0] * a[1:, 1] - a[1:, 0] * a[:-1, 1])  # shoelace over both lobes
    assert abs(signed) < 1e-9  # equal areas, opposite senses
    assert np.all(a[:4000, 0] >= -1e-12) and np.all(a[4001:, 0] <= 1e-12)


def test_smooth_profile_starts_and_stops_each_edge():
    gait = make_gait("square", A, 4.0, profile="smooth")
    _, ad, _ = gait(np.array([0.0, 1.0, 2.0, 3.0]))
    np.testing.assert_allclose(ad, 0.0, atol=1e-12)


@pytest.mark.parametrize("kind", ["square", "bisquare", "circle"])
def test_amplitude_beyond_joint_range_is_rejected(kind):
    with pytest.raises(ConfigError, match="beyond the joint range"):
        make_gait(kind, 1.2, 4.0, joint_limit_rad=1.0)


def test_ellipse_ratio_counts_toward_the_range():
    with pytest.raises(ConfigError):
        make_gait("circle", 0.8, 4.0, ellipse_ratio=2.0, joint_limit_rad=math.pi / 2)


def test_corner_parsing():
    assert parse_corners("0.1,0.2; -0.3,0.4;0,0") == ((0.1, 0.2), (-0.3, 0.4), (0.0, 0.0))
    with pytest.raises(ConfigError, match="expected 'a1,a2"):
        parse_corners("a,b")
