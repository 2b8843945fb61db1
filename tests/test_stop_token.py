"""Interruption reaches the loops as an argument: a program that embeds the twin stops one run by its own
token, from another thread, and leaves every other run alone; no process-wide state is involved."""

from __future__ import annotations

import threading

import pytest

from controllers.gaits import gait_from_params
from purcell_twin.settings import config
from twin.analytic import AnalyticModel
from twin.errors import Terminated
from twin.plant import AnalyticPlant
from twin.stop import StopToken
from twin.twin_plant import TwinPlant


def test_a_token_stops_its_own_twin_and_no_other():
    params = config.load()
    gait = gait_from_params(params)
    mine, other = StopToken(), StopToken()
    stopped, free = TwinPlant(params, mine), TwinPlant(params, other)
    for plant in (stopped, free):
        plant.reset(shape=gait.start)
        plant.set_reference(gait)
    mine.request(Terminated)
    with pytest.raises(Terminated):
        stopped.advance(gait.period_s)
    free.advance(gait.period_s)  # its own token was not set
    assert stopped.time_s() == 0.0 and free.time_s() == pytest.approx(gait.period_s)


def test_a_request_from_another_thread_stops_a_long_run_at_its_next_check_point():
    """A 200-cycle analytic run, stopped by a thread after 0.2 s: it ends with the cycles done by then."""
    params = config.load(dotted={"gait.cycles": 200})
    token = StopToken()
    threading.Timer(0.2, token.request).start()
    traj = AnalyticModel(params, token).simulate(gait_from_params(params), 200, keep_partial=True)
    assert traj.extra["status"] == "interrupted" and 0 < traj.cycles < 200


def test_a_fresh_token_never_stops_and_the_analytic_plant_checks_its_own():
    params = config.load()
    gait = gait_from_params(params)
    token = StopToken()
    plant = AnalyticPlant(params, token)
    plant.reset(shape=gait.start)
    plant.set_reference(gait)
    plant.advance(gait.period_s)
    token.request()
    with pytest.raises(KeyboardInterrupt):
        plant.advance(gait.period_s)
