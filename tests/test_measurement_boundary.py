"""The controllers see the robot only as a real robot shows itself: the follower through its actuation and
the motion capture's time-stamped samples, motor identification through voltages and its encoder log. A
plant whose truth raises when read still runs them, to the same result as the plant itself."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.follower import EventTriggeredFollower
from controllers.motor_id import identify
from controllers.path import scenario
from purcell_twin.runs.characterisation import library
from purcell_twin.settings import config
from twin.mocap import MotionCapture
from twin.plant import AnalyticPlant
from twin.twin_plant import TwinPlant


class OnlyWhatARobotShows:
    """A plant behind the controllers' interfaces: its actuation, its clock and its encoder log; reading its
    pose or its recorded truth fails the test."""

    SHOWN = ("reset", "set_reference", "advance", "time_s", "set_voltage", "encoder_readings", "control_period_s")

    def __init__(self, plant):
        self._plant = plant

    def __getattr__(self, name: str):
        if name not in self.SHOWN:
            raise AssertionError(f"a controller read the plant's {name}, which a real robot does not give")
        return getattr(self._plant, name)


@pytest.mark.parametrize("delay_s, loss", [(0.1, 0.0), (2.0, 0.3)], ids=["default mocap", "late and lossy"])
def test_the_follower_runs_on_actuation_and_motion_capture_alone(prototype, delay_s, loss):
    """The same run, to the last bit, whether or not the follower could have read the plant's truth."""
    params = config.apply(prototype, dotted={"mocap.delay_s": delay_s, "mocap.loss": loss, "follow.path_length_m": 0.6})
    f = params.follow
    logs = []
    for hidden in (False, True):
        plant = AnalyticPlant(params)
        primitives = library(plant, f.amplitude_rad, f.period_s)  # characterised on the truth, beforehand
        mocap = MotionCapture(params.mocap, truth=plant.trajectory)
        follower = EventTriggeredFollower(f, scenario("inclined", f.path_length_m), primitives, mocap)
        logs.append(follower.run(OnlyWhatARobotShows(plant) if hidden else plant, (0.0, 0.0, 0.0)))
        assert len(mocap.capture_t) > 10
    assert logs[1].reached_end
    assert logs[1].events == logs[0].events and logs[1].estimates[-1]["t_s"] == logs[0].estimates[-1]["t_s"]
    np.testing.assert_array_equal(logs[1].estimates[-1]["pose"], logs[0].estimates[-1]["pose"])


def test_the_estimator_waits_for_the_motion_captures_latency_as_the_samples_show_it(prototype):
    """A primitive's belief is final once every sample captured during it has arrived: with a 3 s latency not
    at its end, and so only after the next primitive (2 s) and the one after."""
    params = config.apply(prototype, dotted={"mocap.delay_s": 3.0, "mocap.noise_m": 0.0, "mocap.noise_rad": 0.0})
    f = params.follow
    plant = AnalyticPlant(params)
    primitives = library(plant, f.amplitude_rad, f.period_s)
    follower = EventTriggeredFollower(
        f, scenario("straight", 0.3), primitives, MotionCapture(params.mocap, truth=plant.trajectory)
    )
    follower.run(OnlyWhatARobotShows(plant), (0.0, 0.0, 0.0))
    history = follower.estimator.history
    assert [run.final for run in history[-2:]] == [False, False]
    assert history[-3].final and history[-3].t_end_s + 3.0 <= history[-1].t_end_s + 1e-9


@pytest.mark.slow
def test_motor_identification_runs_on_voltages_and_the_encoder_log(prototype):
    visible = identify(OnlyWhatARobotShows(TwinPlant(prototype)), prototype)
    direct = identify(TwinPlant(prototype), prototype)
    assert visible == direct
    assert visible["rear"].K_rad_s_per_v > 0
