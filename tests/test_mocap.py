"""The motion-capture model: sample times, latency, loss and noise statistics, reproducibility."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twin.mocap import MotionCapture
from twin.params import Mocap


def truth(duration_s: float = 600.0):
    t = np.linspace(0.0, duration_s, round(duration_s * 100) + 1)
    return t, np.c_[0.01 * t, np.sin(t), 0.1 * t]


def test_samples_at_the_rate_arrive_after_the_delay():
    mocap = MotionCapture(Mocap(rate_hz=10.0, delay_s=0.3, noise_m=0.0, noise_rad=0.0, loss=0.0, seed=1))
    t, pose = truth(2.0)
    mocap.observe(t, pose)
    np.testing.assert_allclose(mocap.capture_t, np.arange(21) / 10)
    got_t, got = mocap.received(1.0)
    np.testing.assert_allclose(got_t, np.arange(8) / 10)  # captured at <= 0.7 s, arrived by 1.0 s
    np.testing.assert_allclose(got, np.c_[0.01 * got_t, np.sin(got_t), 0.1 * got_t], atol=2e-5)  # interpolated
    assert len(mocap.received(1.0, since_s=0.5)[0]) == 3


def test_loss_and_noise_have_the_configured_statistics():
    """6000 samples: loss within 3 binomial standard deviations, noise standard deviations within 5 %
    (the sampling error of a standard deviation from n samples is about 1 / sqrt(2 n) = 1 %)."""
    settings = Mocap(rate_hz=10.0, delay_s=0.0, noise_m=0.002, noise_rad=0.01, loss=0.2, seed=3)
    mocap = MotionCapture(settings)
    t, pose = truth()
    mocap.observe(t, pose)
    n = len(mocap.capture_t)
    lost = mocap.statistics()["lost"]
    assert abs(lost - 0.2 * n) < 3 * np.sqrt(n * 0.2 * 0.8)
    got_t, got = mocap.received(t[-1])
    err = got - np.c_[0.01 * got_t, np.sin(got_t), 0.1 * got_t]
    assert np.std(err[:, 0]) == pytest.approx(0.002, rel=0.05)
    assert np.std(err[:, 2]) == pytest.approx(0.01, rel=0.05)


def test_same_seed_same_samples_and_the_seed_matters():
    settings = dataclasses.replace(Mocap(), loss=0.3)
    t, pose = truth(60.0)
    runs = []
    for seed in (5, 5, 6):
        m = MotionCapture(dataclasses.replace(settings, seed=seed))
        m.observe(t[:3001], pose[:3001])  # in two parts, as the follower feeds it
        m.observe(t, pose)
        runs.append((np.array(m.pose), np.array(m.arrived)))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert not np.array_equal(runs[0][1], runs[2][1])
