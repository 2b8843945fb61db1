"""Gaits: shape-space geometry, derivatives, traversal sense and joint-range checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.gaits import (
    ANCHOR_PULL_SHARE,
    AnchoredLoop,
    FourierGait,
    make_gait,
    parse_corners,
    started_later,
)
from twin.errors import ConfigError

A = 0.6
FOURIER_TWO_HARMONICS = [[0.1, -0.2], [0.5, 0.1], [0.2, 0.6], [0.15, -0.1], [-0.05, 0.2]]  # rad


@pytest.mark.parametrize("kind", ["square", "bisquare", "circle", "fourier"])
@pytest.mark.parametrize("profile", ["linear", "smooth"])
def test_derivatives_are_consistent(kind, profile):
    """alpha_dot and alpha_ddot are the time derivatives of alpha (central differences away from corners)."""
    gait = make_gait(kind, A, 4.0, profile=profile, fourier=FOURIER_TWO_HARMONICS)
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


def test_the_ellipse_is_its_closed_form():
    """Counter-clockwise and clockwise: (A cos phi, r A sin phi) with phi = +-2 pi t / T, and its derivatives."""
    t = np.linspace(-3.0, 9.0, 97)
    for direction, sense in (("ccw", 1.0), ("cw", -1.0)):
        a, ad, add = make_gait("circle", A, 4.0, direction, ellipse_ratio=0.5)(t)
        w = sense * 2 * math.pi / 4.0
        c, s = np.cos(w * t), np.sin(w * t)
        np.testing.assert_allclose(a, np.c_[A * c, 0.5 * A * s], atol=1e-14)
        np.testing.assert_allclose(ad, np.c_[-A * w * s, 0.5 * A * w * c], atol=1e-14)
        np.testing.assert_allclose(add, -(w**2) * a, atol=1e-14)


@pytest.mark.parametrize("direction", ["ccw", "cw"])
def test_a_one_harmonic_fourier_gait_is_the_ellipse_gait(direction):
    """(mean 0, cos (A, 0), sin (0, r A)) is the ellipse gait, to the last bits, in both senses."""
    t = np.linspace(-3.0, 9.0, 97)
    ellipse = make_gait("circle", A, 4.0, direction, ellipse_ratio=0.5)
    fourier = make_gait("fourier", 0.0, 4.0, direction, fourier=[[0, 0], [A, 0], [0, 0.5 * A]])
    for e, f in zip(ellipse(t), fourier(t)):
        np.testing.assert_allclose(f, e, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(fourier.start, ellipse.start)


def test_a_fourier_gait_is_its_series_with_its_derivatives():
    """Two harmonics against the series written out here, and its derivatives by differences; cw is the
    same loop backwards in time."""
    c = np.array(FOURIER_TWO_HARMONICS)
    T = 2.5
    t = np.linspace(-1.0, 6.0, 301)
    phi = 2 * math.pi * t / T
    series = c[0] + np.outer(np.cos(phi), c[1]) + np.outer(np.sin(phi), c[2])
    series += np.outer(np.cos(2 * phi), c[3]) + np.outer(np.sin(2 * phi), c[4])
    gait = make_gait("fourier", 0.0, T, fourier=FOURIER_TWO_HARMONICS)
    a, ad, add = gait(t)
    np.testing.assert_allclose(a, series, atol=1e-14)
    h = 1e-6
    np.testing.assert_allclose((gait(t + h)[0] - gait(t - h)[0]) / (2 * h), ad, atol=1e-8)
    np.testing.assert_allclose((gait(t + h)[1] - gait(t - h)[1]) / (2 * h), add, atol=1e-6)
    np.testing.assert_allclose(gait.start, c[0] + c[1] + c[3], atol=1e-15)
    backwards = make_gait("fourier", 0.0, T, "cw", fourier=FOURIER_TWO_HARMONICS)
    np.testing.assert_allclose(backwards(t)[0], gait(-t)[0], atol=1e-14)


def test_the_fourier_range_check_finds_the_peak_between_samples():
    """The largest |alpha| of a series whose peak falls between the phase samples is found to 1e-9 rad
    (the second harmonic's phase is chosen so), and a gait just inside the range is accepted, just outside
    refused; a series of the wrong length or without motion is refused naming gait.fourier."""
    from controllers.shape_space import fourier_angle, fourier_peak

    c = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.3 * math.cos(0.0123), 0.0], [0.3 * math.sin(0.0123), 0.0]])
    fine = np.linspace(0, 2 * math.pi, 2_000_001)
    truth = float(np.max(np.abs(fourier_angle(c, 0, fine))))
    assert abs(fourier_peak(c) - truth) < 1e-9
    make_gait("fourier", 0.0, 1.0, fourier=c, joint_limit_rad=truth + 1e-9)
    with pytest.raises(ConfigError, match="gait.fourier: the gait reaches"):
        make_gait("fourier", 0.0, 1.0, fourier=c, joint_limit_rad=truth - 1e-6)
    for rows, why in (([[0, 0], [1, 0]], "2 H \\+ 1 rows"), ([[0.1, 0], [0, 0], [0, 0]], "does not move")):
        with pytest.raises(ConfigError, match=f"gait.fourier: .*{why}"):
            make_gait("fourier", 0.0, 1.0, fourier=rows)


def test_replayed_joints_are_scipys_cubic_spline_beyond_the_samples_too():
    """The recorded joints' piecewise form (twin.joint_motion) equals scipy's CubicSpline and its first two
    derivatives, inside the samples and where its end cubics extend them."""
    from scipy.interpolate import CubicSpline

    from twin.joint_motion import ReplayedJoints

    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.2, 3.0, 25))
    alpha = rng.normal(0, 0.5, (25, 2))
    spline, replayed = CubicSpline(t, alpha, axis=0), ReplayedJoints(t, alpha, 4.0)
    probe = np.linspace(-0.5, 3.7, 301)
    for order, values in enumerate(replayed(probe)):
        np.testing.assert_allclose(values, spline(probe, order), rtol=1e-12, atol=1e-10)


def test_a_reference_started_later_is_shifted_in_time_and_angle():
    """The smooth square started at t0 = 1.3 s on joints mounted 0.03 and -0.02 rad off: its values are the
    gait's 1.3 s earlier plus the offsets, and its corners (the square's at 0, 1, 2, 3 s) fall at 0.3, 1.3,
    2.3 and 3.3 s of each period, where the shifted joints stand still on a corner (+-A, +-A) + the offsets
    and nowhere between them."""
    from twin.plant import Shifted

    gait, zero = make_gait("square", A, 4.0, profile="smooth"), np.array([0.03, -0.02])
    later = Shifted(gait, 1.3, zero)
    t = np.linspace(-2.0, 11.0, 131)
    (a, ad, add), (b, bd, bdd) = later(t), gait(t - 1.3)
    np.testing.assert_allclose(a, b + zero, atol=1e-14)
    np.testing.assert_allclose(np.c_[ad, add], np.c_[bd, bdd], atol=1e-12)
    np.testing.assert_allclose(later.breakpoints, [0.3, 1.3, 2.3, 3.3], atol=1e-12)
    np.testing.assert_allclose(later.start, gait.start + zero, atol=1e-15)
    corners = (later.breakpoints[None] + 4.0 * np.arange(-1, 3)[:, None]).ravel()
    at, at_dot, _ = later(corners)
    np.testing.assert_allclose(np.abs(at - zero), A, atol=1e-12)  # on a corner of the square
    np.testing.assert_allclose(at_dot, 0.0, atol=1e-12)  # the smooth profile stops there
    between, between_dot, _ = later(corners + 0.5)  # mid-edge: one joint at 0 (+ offset), moving
    assert np.all(np.min(np.abs(between - zero), axis=1) < 1e-12)
    assert np.all(np.max(np.abs(between_dot), axis=1) > 0.5)
    np.testing.assert_allclose(later.corners_between(0.0, 4.0), [0.0, 0.3, 1.3, 2.3, 3.3, 4.0], atol=1e-12)


def test_the_motor_bench_profile_is_linear_between_its_knots_and_held_outside():
    from purcell_twin.runs.motor_tuning import JointProfile

    knots, angles = np.array([0.0, 0.2, 0.2 + 1e-9, 10.0]), np.array([-1.0, -1.0, 1.0, 1.0])
    profile = JointProfile(1, knots, angles)
    t = np.concatenate([[-1.0, 0.2 + 5e-10], np.linspace(0, 12, 121)])
    alpha = profile(t)[0]
    np.testing.assert_allclose(alpha[:, 1], np.interp(t, knots, angles), atol=1e-12)
    assert np.all(alpha[:, 0] == 0.0)


def test_an_anchored_loop_starts_and_ends_at_its_anchor_and_runs_the_loop_between_its_pulls():
    """An AnchoredLoop is its anchor at the start and the end of its period, so it chains with any gait through that
    shape; it is continuous where its pull starts and ends, with consistent derivatives; and between the pulls every
    instant lies on the loop itself (within 1e-4 rad of 200 000 samples of it, 3e-5 rad apart), started where the
    loop comes nearest the anchor."""
    anchor, period = np.array([-0.9, 0.3]), 2.0
    loop = AnchoredLoop(np.array(FOURIER_TWO_HARMONICS), anchor, period)
    np.testing.assert_allclose(loop.start, anchor)
    np.testing.assert_allclose(loop(np.array([0.0, period - 1e-9]))[0], [anchor, anchor], atol=1e-7)  # periodic
    pull = ANCHOR_PULL_SHARE * period
    for join in (pull, period - pull):
        before, after = loop(np.array([join - 1e-9]))[0], loop(np.array([join + 1e-9]))[0]
        np.testing.assert_allclose(before, after, atol=1e-7)
    t = np.linspace(0.01, period - 0.01, 397)
    t = t[np.min(np.abs(t[:, None] - np.array([pull, period - pull])[None]), axis=1) > 1e-3]
    h = 1e-6
    np.testing.assert_allclose((loop(t + h)[0] - loop(t - h)[0]) / (2 * h), loop(t)[1], atol=1e-6)
    phases = np.linspace(0, 2 * math.pi, 200_000, endpoint=False)
    curve = FourierGait(np.array(FOURIER_TWO_HARMONICS), 2 * math.pi)(phases)[0]
    between = loop(np.linspace(pull, period - pull, 101))[0]
    gaps = np.min(np.linalg.norm(between[:, None] - curve[None], axis=2), axis=1)
    assert gaps.max() < 1e-4
    nearest = float(phases[np.argmin(np.linalg.norm(curve - anchor, axis=1))])  # where the loop is entered
    expected = FourierGait(started_later(np.array(FOURIER_TWO_HARMONICS), nearest), period)
    middle = np.linspace(pull, period - pull, 41)
    np.testing.assert_allclose(loop(middle)[0], expected(middle)[0], atol=3e-3)  # the class searches 0.1 deg apart
