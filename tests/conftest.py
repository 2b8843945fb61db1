"""Shared fixtures: resolved parameter sets and small helpers for the physics tests."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from twin import config


@pytest.fixture(scope="session")
def prototype():
    return config.load()


@pytest.fixture(scope="session")
def symmetric():
    return config.load("symmetric")


@dataclass(frozen=True)
class HoldShape:
    """A 'gait' that holds the joints still at a given shape (for free-motion tests)."""

    shape: tuple
    period_s: float = 1.0

    @property
    def start(self):
        return np.array(self.shape, dtype=float)

    @property
    def breakpoints(self):
        return np.array([0.0])

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        a = np.broadcast_to(np.array(self.shape, dtype=float), t.shape + (2,)).copy()
        return a, np.zeros_like(a), np.zeros_like(a)
