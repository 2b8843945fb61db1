"""Shared fixtures: resolved parameter sets and small helpers for the physics tests."""

from __future__ import annotations

import atexit
import shutil
import sys
import tempfile
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import settings
from hypothesis.configuration import set_hypothesis_home_dir

from purcell_twin.settings import config
from twin.joint_motion import JointMotion

# the tests write nothing into the working tree: no example database, Hypothesis' caches in a temporary folder
settings.register_profile("no-database", database=None)
settings.load_profile("no-database")
_HYPOTHESIS_HOME = tempfile.mkdtemp(prefix="purcell-twin-hypothesis-")
set_hypothesis_home_dir(_HYPOTHESIS_HOME)
atexit.register(shutil.rmtree, _HYPOTHESIS_HOME, ignore_errors=True)


@pytest.fixture(autouse=True)
def _run_in_a_temporary_folder(tmp_path, monkeypatch):
    """Every test runs in a folder of its own, so that what it writes relative to the current folder (MuJoCo's
    MUJOCO_LOG.TXT, a run's default outputs) stays out of the checkout."""
    monkeypatch.chdir(tmp_path)


@pytest.fixture(autouse=True)
def _characterise_anew():
    """Every test starts with no library kept from another test's run (purcell_twin.runs.follow_run.follower_library),
    so that what it characterises, or stops while characterising, does not depend on the tests before it."""
    follow_run = sys.modules.get("purcell_twin.runs.follow_run")  # not imported here for a test that does not
    if follow_run is not None:
        follow_run.forget_library()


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
    def motion(self) -> JointMotion:
        poly = np.zeros((1, 4, 2))
        poly[0, 0] = self.shape
        return JointMotion.polynomial([0.0, self.period_s], poly)

    @property
    def start(self):
        return np.array(self.shape, dtype=float)

    @property
    def breakpoints(self):
        return np.array([0.0])

    def __call__(self, t):
        return self.motion(t)
