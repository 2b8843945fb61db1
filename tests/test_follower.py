"""The event-triggered follower: trigger table, cadence, primitives run whole, estimation from mocap, and
closed against open loop on both plants."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controllers.follower import EventTriggeredFollower, deviation_event, estimate_end_pose
from controllers.path import scenario
from controllers.primitives import candidate_gaits, library
from purcell_twin.follow_run import run_follow
from twin import config
from twin.mocap import MotionCapture
from twin.se2 import compose
from twin.trajectory import Trajectory


class KinematicPlant:
    """A plant that moves like an ideal unicycle: each primitive a fixed body-frame motion spread evenly
    over its period (no wobble); translation may carry a constant heading drift."""

    control_period_s = 0.005

    def __init__(self, amplitude, period, step=0.05, turn=0.15, drift=0.0):
        gaits = candidate_gaits(amplitude, period)
        self.motion = [
            (gaits["square_cw"], (step, 0.0, drift)),
            (gaits["square_ccw"], (-step, 0.0, drift)),
            (gaits["bisquare_a"], (0.0, 0.0, -turn)),
            (gaits["bisquare_b"], (0.0, 0.0, turn)),
        ]
        self.reset()

    def reset(self, pose=(0.0, 0.0, 0.0), shape=(0.0, 0.0), velocity=(0.0, 0.0, 0.0)):
        self.t, self.poses, self.times = 0.0, [np.array(pose, dtype=float)], [0.0]

    def set_reference(self, reference, t0=None):
        self.delta = next(np.array(m) for g, m in self.motion if np.array_equal(g.corners, reference.corners))

    def advance(self, duration_s):
        start, n = self.poses[-1], round(duration_s * 100)
        for k in range(1, n + 1):
            self.poses.append(compose(start, self.delta * k / n))
            self.times.append(self.t + duration_s * k / n)
        self.t += duration_s

    def time_s(self):
        return self.t

    def pose(self):
        return self.poses[-1].copy()

    def trajectory(self):
        pose = np.array(self.poses)
        zeros = np.zeros((len(pose), 2))
        return Trajectory(np.array(self.times), pose, np.zeros_like(pose), zeros, zeros, 0.0, 0, 0.0)


def kinematic_run(prototype, path="straight", drift=0.0, **follow):
    params = config.apply(
        prototype,
        dotted={**{f"follow.{k}": v for k, v in follow.items()}, "mocap.noise_m": 0.0, "mocap.noise_rad": 0.0},
    )
    f = params.follow
    plant = KinematicPlant(f.amplitude_rad, f.period_s, drift=drift)
    prims = library(plant, f.amplitude_rad, f.period_s)
    follower = EventTriggeredFollower(f, scenario(path, f.path_length_m), prims, MotionCapture(params.mocap))
    return follower.run(plant, (0.0, 0.0, 0.0)), f


@pytest.mark.parametrize(
    "error, rate, expected",
    [
        (0.05, 0.01, False),  # inside the band, leaving: no event
        (-0.05, -0.01, False),
        (0.15, 0.01, True),  # outside, leaving
        (-0.15, -0.01, True),
        (0.15, -0.01, False),  # outside, approaching: let it come back
        (-0.15, 0.01, False),
        (0.10, 0.01, True),  # on the threshold counts as outside
        (0.15, 0.0, False),  # outside but not moving away
    ],
)
def test_deviation_trigger_table(error, rate, expected):
    assert deviation_event(error, rate, 0.10) is expected


def test_primitives_run_whole_and_the_trigger_is_evaluated_every_n_translations(prototype):
    for n in (1, 3, 4):
        log, f = kinematic_run(prototype, drift=0.03, eval_every=n)
        starts = np.array([p["t_start_s"] for p in log.primitives])
        ends = np.array([p["t_end_s"] for p in log.primitives])
        np.testing.assert_allclose(ends - starts, f.period_s)  # every primitive ran to its end
        np.testing.assert_allclose(starts[1:], ends[:-1])  # none started before the previous one ended
        names = [p["name"] for p in log.primitives]
        eval_times = [e["t_s"] for e in log.evaluations]
        assert len(eval_times) >= 3
        count = 0
        for p, name in zip(log.primitives, names):
            count = count + 1 if name == "translate" else 0
            if any(abs(p["t_end_s"] - t) < 1e-9 for t in eval_times):
                assert count == n
                count = 0
        assert any(e["kind"] == "deviation" for e in log.events)  # the drift was caught


def test_entering_a_new_segment_is_an_event_and_turns_to_its_heading(prototype):
    log, f = kinematic_run(prototype, path="combined")
    kinds = [(e["kind"], e["segment"]) for e in log.events]
    assert kinds[0] == ("segment", 0) and ("segment", 1) in kinds and log.reached_end
    t_event = next(e["t_s"] for e in log.events if e["segment"] == 1)
    assert any(abs(e["t_s"] - t_event) < 1e-9 for e in log.evaluations)  # decided at an evaluation
    after = [p["name"] for p in log.primitives if p["t_start_s"] >= t_event - 1e-9]
    assert after[0] == "rotate_right"  # from 45 deg down to 0 deg
    assert abs(log.estimates[-1][2]) < 0.15 / 2 + 1e-9  # heading corrected to within half a rotation


def test_no_drift_no_deviation_events(prototype):
    log, _ = kinematic_run(prototype, path="straight")
    assert [e["kind"] for e in log.events] == ["segment"] and log.reached_end


def test_estimator_recovers_the_pose_from_partial_noisy_samples(prototype):
    """Samples from the middle of a primitive (delay and losses cut the rest) give back its end pose."""
    f = prototype.follow
    plant = KinematicPlant(f.amplitude_rad, f.period_s, drift=0.02)
    prim = library(plant, f.amplitude_rad, f.period_s)["translate"]
    start = np.array([0.3, -0.2, 0.4])
    t = np.linspace(0.2, 0.8 * f.period_s, 13)
    samples = compose(start, prim.at(t))
    end = estimate_end_pose(t, samples, 0.0, prim, start_guess=np.zeros(3))
    np.testing.assert_allclose(end, compose(start, prim.net), atol=1e-12)
    np.testing.assert_allclose(estimate_end_pose(t[:0], samples[:0], 0.0, prim, start), compose(start, prim.net))


# -- both plants ---------------------------------------------------------------------------------------
RUNS: dict = {}


def follow(plant: str, path: str, open_loop: bool = False, **dotted):
    key = (plant, path, open_loop, tuple(sorted(dotted.items())))
    if key not in RUNS:
        params = config.load(
            dotted={"follow.path": path, "follow.open_loop": open_loop, "follow.plant": plant, **dotted}
        )
        RUNS[key] = run_follow(params)[0]
    return RUNS[key]


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["analytic", "twin"])
@pytest.mark.parametrize("path", ["straight", "inclined", "combined"])
def test_closed_loop_reaches_the_end(plant, path):
    """Measured today: max |e| 0.21-0.33 m (0.33 m on the twin's combined path, 3.3 e_th: the follower
    does not keep its band yet); the bound, 1.2 times the worst, fails a follower that strays further."""
    s = follow(plant, path)
    assert s["reached_end"] and s["n_rotation_primitives"] > 0
    assert s["max_abs_error_m"] < 0.4


def cross_current(path: str, speed: float = 0.01) -> dict:
    """A current square to the path's (first) direction, to its left."""
    heading = scenario(path, 1.5).heading(0)
    return {"fluid.current_x_mps": -speed * math.sin(heading), "fluid.current_y_mps": speed * math.cos(heading)}


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["analytic", "twin"])
@pytest.mark.parametrize("path", ["straight", "inclined"])
@pytest.mark.parametrize("current", [False, True], ids=["still", "cross_current"])
def test_closed_loop_beats_open_loop_threefold(plant, path, current):
    """The prototype's imperfections (motor spread, off-centre contents, a rear link 2 degrees off) make
    the open loop veer off; a 1 cm/s current square to the path pushes it further."""
    extra = cross_current(path) if current else {}
    closed, opened = follow(plant, path, **extra), follow(plant, path, open_loop=True, **extra)
    assert closed["reached_end"]
    assert opened["n_rotation_primitives"] > 0 or path == "straight"  # the same initial alignment
    assert [e["kind"] for e in opened["events"]] == ["segment"]
    assert opened["mse_m2"] >= 3 * closed["mse_m2"]


@pytest.mark.slow
def test_follower_copes_with_a_slow_lossy_mocap():
    s = follow("twin", "straight", **{"mocap.delay_s": 0.3, "mocap.loss": 0.2})
    assert s["reached_end"]
    lost = s["mocap"]["lost"] / s["mocap"]["captured"]
    assert 0.15 < lost < 0.25


@pytest.mark.slow
def test_same_seed_same_result():
    params = config.load(dotted={"follow.path": "straight", "mocap.loss": 0.1, "mocap.noise_m": 0.005})
    a, b, c = (run_follow(config.apply(params, dotted={"mocap.seed": seed})) for seed in (7, 7, 8))

    def text(run):
        return json.dumps({k: v for k, v in run[0].items() if k != "wall_time_s"}, sort_keys=True)

    assert text(a) == text(b)
    for key in a[1]:
        np.testing.assert_array_equal(a[1][key], b[1][key])
    assert a[0]["mocap"] != c[0]["mocap"] or not np.array_equal(a[1]["mocap_pose"], c[1]["mocap_pose"])


def test_the_true_error_counts_the_distance_past_a_segments_end():
    """A swimmer carried along the line far past the end of the path is far from it, not on it."""
    from controllers.follower import FollowLog
    from purcell_twin.follow_run import true_errors

    path = scenario("straight", 1.0)
    log = FollowLog(primitives=[{"name": "translate", "t_start_s": 0.0, "t_end_s": 2.0, "segment": 0}])
    t = np.array([0.0, 1.0, 2.0])
    pose = np.array([[0.5, 0.1, 0.0], [1.0, 0.0, 0.0], [795.0, 0.0, 0.0]])
    error, segment = true_errors(path, log, t, pose)
    np.testing.assert_allclose(error, [0.1, 0.0, 794.0])
    assert list(segment) == [0, 0, 0]
