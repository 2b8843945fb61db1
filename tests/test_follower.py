"""The event-triggered follower: trigger table, cadence, primitives run whole, the cycle-mean estimator (with
delay, noise and loss), and on both plants the band, the paper's qualitative results and a slow mocap.

The tests on the plants take their mocap seed at random from ``SEEDS``, one per test process, so that the
tests of one plant and path share their runs (every seed of the set passes here); a failure names the
seed."""

from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest

from controllers.estimator import CycleMeanEstimator, cycle_mean_from_samples
from controllers.follower import EventTriggeredFollower, FollowLog, deviation_event
from controllers.path import scenario
from controllers.primitives import Primitive, candidate_gaits
from purcell_twin.characterisation import library
from purcell_twin.follow_run import run_follow
from purcell_twin.follow_score import AUDIT_MARGIN_M, SCORE_KEYS, audit_trigger, measure_truth, score, true_errors
from twin import config
from twin.mocap import MotionCapture
from twin.se2 import compose
from twin.trajectory import Trajectory


class KinematicPlant:
    """A plant that moves like an ideal unicycle: each primitive a fixed body-frame motion spread evenly
    over its period (no wobble); translation may carry a constant heading drift."""

    control_period_s = 0.005

    def __init__(self, amplitude, period, step=0.05, turn=0.15, drift=0.0):
        self.current = np.zeros(2)  # m/s, a uniform water velocity that carries the swimmer along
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
            carried = np.append(self.current * duration_s * k / n, 0.0)
            self.poses.append(compose(start, self.delta * k / n) + carried)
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
    follower = EventTriggeredFollower(
        f, scenario(path, f.path_length_m), prims, MotionCapture(params.mocap, plant.trajectory)
    )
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
    for n in (2, 3, 4):
        log, f = kinematic_run(prototype, drift=0.03, eval_every=n, anticipate=False)  # the paper's trigger
        starts = np.array([p["t_start_s"] for p in log.primitives])
        ends = np.array([p["t_end_s"] for p in log.primitives])
        np.testing.assert_allclose(ends - starts, f.period_s)  # every primitive ran to its end
        np.testing.assert_allclose(starts[1:], ends[:-1])  # none started before the previous one ended
        eval_times = [e["t_s"] for e in log.evaluations]
        assert len(eval_times) >= 3
        count = 0
        for p in log.primitives:
            count = count + 1 if p["name"] == "translate" else 0
            if any(abs(p["t_end_s"] - t) < 1e-9 for t in eval_times):
                assert count == n
                count = 0
        assert any(e["kind"] == "deviation" for e in log.events)  # the drift was caught


def test_an_evaluation_waits_until_two_translations_after_a_correction_are_observed(prototype):
    """With ``eval_every`` = 1 the deviation condition still needs de/dt measured after the last correction."""
    log, _ = kinematic_run(prototype, drift=0.03, eval_every=1)
    assert log.evaluations
    for evaluation in log.evaluations:
        before = [p["name"] for p in log.primitives if p["t_end_s"] <= evaluation["t_s"] + 1e-9]
        assert before[-2:] == ["translate", "translate"]


def test_entering_a_new_segment_is_an_event_and_turns_to_its_heading(prototype):
    """The event fires at the end of the primitive in which the estimate passes the segment's end."""
    log, f = kinematic_run(prototype, path="combined")
    kinds = [(e["kind"], e["segment"]) for e in log.events]
    assert kinds[0] == ("segment", 0) and ("segment", 1) in kinds and log.reached_end
    t_event = next(e["t_s"] for e in log.events if e["segment"] == 1)
    passed = next(b["t_s"] for b in log.estimates if b["segment"] == 1)
    assert abs(t_event - passed) < 1e-9
    after = [p["name"] for p in log.primitives if p["t_start_s"] >= t_event - 1e-9]
    assert after[0] == "rotate_right"  # from 45 deg down to 0 deg
    assert abs(log.estimates[-1]["pose"][2]) < 0.15 / 2 + 1e-9  # heading corrected to within half a rotation


def test_a_correction_never_turns_back(prototype):
    """Rotations that turn 2.5 times what they did when characterised overshoot the target by more than
    half a step: the correction stops there, it does not turn back (no left and right rotations in turn);
    the next evaluation, after translations, sees the overshoot measured."""
    params = config.apply(prototype, dotted={"mocap.noise_m": 0.0, "mocap.noise_rad": 0.0})
    f = params.follow
    plant = KinematicPlant(f.amplitude_rad, f.period_s, drift=0.03)
    prims = library(plant, f.amplitude_rad, f.period_s)
    plant.motion = [(g, (m[0], m[1], 2.5 * m[2]) if m[0] == 0 else m) for g, m in plant.motion]
    follower = EventTriggeredFollower(
        f, scenario("combined", f.path_length_m), prims, MotionCapture(params.mocap, plant.trajectory)
    )
    log = follower.run(plant, (0.0, 0.0, 0.0))
    assert sum(p["name"] != "translate" for p in log.primitives) >= 3
    assert_no_alternating_rotations(log.primitives)


def assert_no_alternating_rotations(primitives: list[dict]) -> None:
    names = [p["name"] for p in primitives]
    for a, b in zip(names, names[1:]):
        assert {a, b} != {"rotate_left", "rotate_right"}, names


def test_anticipation_keeps_a_drifting_swimmer_closer_than_the_papers_trigger_alone(prototype):
    """A swimmer turning 0.03 rad every translation: anticipated events correct it before the band's edge,
    and its largest |e| is smaller than with the paper's trigger alone (measured 0.104 m against 0.177 m)."""

    def largest(log):
        return max(abs(b["error_m"]) for b in log.estimates)

    anticipating, f = kinematic_run(prototype, drift=0.03)
    paper, _ = kinematic_run(prototype, drift=0.03, anticipate=False)
    assert "anticipated" in [e["kind"] for e in anticipating.events]
    assert "anticipated" not in [e["kind"] for e in paper.events]
    assert largest(anticipating) < largest(paper) - 0.01
    assert largest(anticipating) < 1.5 * f.threshold_m


def test_no_drift_no_deviation_events(prototype):
    log, _ = kinematic_run(prototype, path="straight")
    assert [e["kind"] for e in log.events] == ["segment"] and log.reached_end


def wobbling_primitive(period=2.0) -> Primitive:
    """A translation that moves 5 cm per cycle while swaying 3 cm and 0.2 rad across it."""
    t = np.linspace(0.0, period, 201)
    phase = 2 * np.pi * t / period
    profile = np.c_[0.05 * t / period, 0.03 * np.sin(phase), 0.2 * np.sin(phase)]
    return Primitive("translate", candidate_gaits(1.0, period)["square_ccw"], t, profile)


def test_the_cycle_mean_comes_back_from_partial_noisy_samples():
    """Samples of part of a cycle (delay and losses cut the rest) give back its cycle-mean pose: exactly
    without noise, within three standard errors with it."""
    prim = wobbling_primitive()
    mean = np.array([0.3, -0.2, 0.4])
    t = np.linspace(0.2, 1.3, 12)
    samples = compose(mean, prim.wobble(t))
    np.testing.assert_allclose(cycle_mean_from_samples(t, samples, 0.0, prim, 0.4), mean, atol=1e-12)
    rng = np.random.default_rng(3)
    sigma = np.array([0.01, 0.01, 0.02])
    noisy = samples + rng.normal(size=samples.shape) * sigma
    error = cycle_mean_from_samples(t, noisy, 0.0, prim, 0.4) - mean
    sway_m = 0.05  # the wobble's reach: a yaw error turns it into a position error
    assert np.all(np.abs(error) < 3 / math.sqrt(len(t)) * (sigma + [sway_m * sigma[2], sway_m * sigma[2], 0.0]))
    # the yaw stays near its guess across the +-pi seam
    turned = np.array([0.0, 0.0, 3 * np.pi - 0.01])
    assert abs(cycle_mean_from_samples(t, compose(turned, prim.wobble(t)), 0.0, prim, turned[2])[2] - turned[2]) < 1e-9


def test_primitives_not_observed_yet_are_predicted_from_the_last_observed():
    """With the motion capture 3 s late the last primitive has no samples yet and the one before only some:
    the estimate of now is predicted through them, exactly on a plant that moves as characterised."""
    params = config.load(dotted={"mocap.delay_s": 3.0, "mocap.noise_m": 0.0, "mocap.noise_rad": 0.0})
    plant = KinematicPlant(params.follow.amplitude_rad, params.follow.period_s)
    prims = library(plant, params.follow.amplitude_rad, params.follow.period_s)
    mocap = MotionCapture(params.mocap, plant.trajectory)
    plant.reset()
    estimator = CycleMeanEstimator(mocap, prims["translate"], (0.0, 0.0, 0.0), drift_pairs=4)
    for name in ["translate"] * 3 + ["rotate_left"] * 2 + ["translate"] * 2:
        t0 = plant.time_s()
        plant.set_reference(prims[name].gait)
        plant.advance(prims[name].period_s)
        estimator.add(prims[name], t0, plant.time_s())
    assert [run.observed for run in estimator.history[-2:]] == [True, False]
    np.testing.assert_allclose(estimator.now(), plant.pose(), atol=1e-9)  # no wobble: the centre is the pose


def test_the_drift_is_measured_from_any_two_observed_primitives():
    """A current carries a swimmer whose primitives were characterised in still water: the estimator
    measures it from consecutive cycle means, rotations included, and predicts with it."""
    params = config.load(dotted={"mocap.noise_m": 0.0, "mocap.noise_rad": 0.0})
    plant = KinematicPlant(params.follow.amplitude_rad, params.follow.period_s)
    prims = library(plant, params.follow.amplitude_rad, params.follow.period_s)
    plant.current = np.array([0.004, -0.007])
    mocap = MotionCapture(params.mocap, plant.trajectory)
    plant.reset()
    estimator = CycleMeanEstimator(mocap, prims["translate"], (0.0, 0.0, 0.0), drift_pairs=4)
    measured = []
    for name in ["rotate_left"] * 2 + ["translate"] * 2:
        t0 = plant.time_s()
        plant.set_reference(prims[name].gait)
        plant.advance(prims[name].period_s)
        estimator.add(prims[name], t0, plant.time_s())
        measured.append(estimator.measured_drift_mps(pairs=4))
    assert measured[0] is None  # one primitive is no pair
    for drift in measured[1:]:
        np.testing.assert_allclose(drift, plant.current, atol=1e-9)


# -- both plants ---------------------------------------------------------------------------------------
SEEDS = (0, 1, 2, 3, 4, 5, 6, 7)
SEED = random.choice(SEEDS)  # one per test process, so that the tests of a plant and path share their runs
CASES = {"case 1": 0.10, "case 2": 0.20}
PLANT_PATHS = [
    pytest.param(plant, path, marks=pytest.mark.xdist_group(f"{plant}-{path}"), id=f"{path}-{plant}")
    for plant in ("analytic", "twin")
    for path in ("straight", "inclined", "combined")
]
RUNS: dict = {}


def follow(plant: str, path: str, open_loop: bool = False, series: bool = False, **dotted):
    """A path-following run on the mocap seed of this process (unless given), cached."""
    dotted = {"mocap.seed": SEED, "follow.threshold_m": CASES["case 1"], **dotted}
    key = (plant, path, open_loop, tuple(sorted(dotted.items())))
    if key not in RUNS:
        params = config.load(
            dotted={"follow.path": path, "follow.open_loop": open_loop, "follow.plant": plant, **dotted}
        )
        RUNS[key] = run_follow(params)
    return RUNS[key] if series else RUNS[key][0]


@pytest.mark.slow
@pytest.mark.parametrize("plant, path", PLANT_PATHS)
@pytest.mark.parametrize("case", CASES)
def test_the_follower_keeps_its_band(plant, path, case):
    """After the first alignment the true cycle-mean |e| stays within e_th plus one evaluation window's drift
    for 90 % of the run and never beyond 1.5 e_th, and no event the truth called for was missed. Measured on
    every seed of the set: 100 % of the time within e_th plus the drift, the largest |e| 1.11 e_th (case 1)
    and 1.16 e_th (case 2)."""
    threshold = CASES[case]
    s = follow(plant, path, **{"follow.threshold_m": threshold})
    assert s["reached_end"], SEED
    assert s["in_band_and_drift_fraction"] >= 0.9, SEED
    assert s["max_abs_cycle_mean_error_m"] <= 1.5 * threshold, SEED
    audit = s["trigger_audit"]
    assert audit["judged"] >= 1 and audit["missed_t_s"] == [], (SEED, audit)


@pytest.mark.slow
@pytest.mark.parametrize("plant, path", PLANT_PATHS)
def test_the_lower_threshold_gives_the_lower_mse_and_at_least_as_many_corrections(plant, path):
    """The paper's qualitative result, on the true trajectory and on its cycle mean. Corrections are counted
    as events that turn the swimmer (deviation and anticipated): the rotation primitives they take also grow
    with how late a correction comes (the twin's straight path: case 1 corrects once with 2 rotations, case
    2 once, later, with 3)."""
    one, two = (follow(plant, path, **{"follow.threshold_m": th}) for th in CASES.values())
    if one["events"] == two["events"] and one["final_pose"] == two["final_pose"]:
        # the same run: neither came near case 1's band, so no threshold made a difference (the analytic
        # combined path on some seeds); a tie is not "lower", and is allowed only then
        assert one["max_abs_cycle_mean_error_m"] < CASES["case 1"], SEED
    elif two["max_abs_cycle_mean_error_m"] < CASES["case 1"] + AUDIT_MARGIN_M:
        # case 2's run skims case 1's band (within the margin the audit does not judge): whether case 1
        # corrects is the noise's call, and a correction that was not needed costs MSE (the analytic
        # inclined path on seed 4: case 2 peaks at 9.5 cm; case 1 corrects once, 32.8 against 29.0 cm^2)
        assert one["reached_end"] and one["max_abs_cycle_mean_error_m"] < CASES["case 1"] + AUDIT_MARGIN_M, SEED
    else:
        assert one["mse_m2"] < two["mse_m2"] and one["mse_cycle_mean_m2"] < two["mse_cycle_mean_m2"], SEED

    def corrections(s):
        return s["events_by_kind"]["deviation"] + s["events_by_kind"]["anticipated"]

    assert corrections(one) >= corrections(two), SEED


def cross_current(path: str, speed: float = 0.01) -> dict:
    """A current square to the path's (first) direction, to its left."""
    heading = scenario(path, 1.5).heading(0)
    return {"fluid.current_x_mps": -speed * math.sin(heading), "fluid.current_y_mps": speed * math.cos(heading)}


@pytest.mark.slow
@pytest.mark.parametrize("plant, path", PLANT_PATHS)
@pytest.mark.parametrize("current", [False, True], ids=["still", "cross_current"])
def test_closed_loop_beats_open_loop(plant, path, current):
    """The prototype's imperfections (motor spread, off-centre contents, a rear link 2 degrees off) make
    the open loop veer off; a 1 cm/s current square to the path pushes it further. Where the open loop
    leaves case 1's band by more than the audit's margin, the closed loop keeps the cycle mean closer to
    the path; in still water its MSE is also at most 2/3 of the open loop's. Under the current the MSE is
    not always lower: on the twin's inclined path, seed 4, case 1 peaks at 14.2 cm against the open loop's
    16.0 but its corrections cost 56.5 against 52.1 cm^2. An open loop that stays inside the band (the
    analytic inclined path, seed 4: 9.5 cm) leaves nothing to beat."""
    extra = cross_current(path) if current else {}
    closed, opened = follow(plant, path, **extra), follow(plant, path, open_loop=True, **extra)
    assert closed["reached_end"]
    assert opened["n_rotation_primitives"] > 0 or path == "straight"  # the same initial alignment
    assert [e["kind"] for e in opened["events"]] == ["segment"]
    if opened["max_abs_cycle_mean_error_m"] > CASES["case 1"] + AUDIT_MARGIN_M:
        assert closed["max_abs_cycle_mean_error_m"] < opened["max_abs_cycle_mean_error_m"], SEED
        if not current:
            assert opened["mse_m2"] >= 1.5 * closed["mse_m2"], SEED


@pytest.mark.slow
@pytest.mark.parametrize(
    "path", [pytest.param(p, marks=pytest.mark.xdist_group(f"twin-{p}")) for p in ("straight", "inclined", "combined")]
)
@pytest.mark.parametrize("delay", [2.0, 3.0])
def test_a_late_lossy_mocap_reaches_the_end_without_a_limit_cycle(path, delay):
    """Samples 2-3 s late (one to one and a half primitives) and 30 % of them lost: the follower predicts
    through the primitives not observed yet, and every correction turns one way."""
    s, series = follow("twin", path, series=True, **{"mocap.delay_s": delay, "mocap.loss": 0.3})
    assert s["reached_end"], SEED
    assert_no_alternating_rotations([{"name": str(n)} for n in series["primitive_name"]])
    prompt = follow("twin", path)
    assert s["n_rotation_primitives"] <= prompt["n_rotation_primitives"] + 4, SEED  # measured: -4 to +2
    assert 0.25 < s["mocap"]["lost"] / s["mocap"]["captured"] < 0.35


@pytest.mark.slow
def test_the_estimate_follows_the_truth_through_noise_delay_and_loss():
    """1 cm of noise, a 2 s delay and 30 % loss: at every evaluation the follower's e is within 1.5 cm of the
    true cycle mean's (measured on every seed of the set: at most 0.80 cm), and two seeds give different
    beliefs (the samples are used)."""
    mocap = {"mocap.noise_m": 0.01, "mocap.delay_s": 2.0, "mocap.loss": 0.3}
    beliefs = []
    for seed in (SEED, (SEED + 1) % len(SEEDS)):
        s, series = follow("twin", "straight", series=True, **mocap, **{"mocap.seed": seed})
        evaluations = np.array([e["t_s"] for e in s["evaluations"]])
        believed = np.array([e["error_m"] for e in s["evaluations"]])
        truth = np.interp(evaluations, series["t"], series["error_cycle_mean_m"])
        assert len(evaluations) >= 4 and np.max(np.abs(believed - truth)) < 0.015, seed
        beliefs.append(series["estimate_error_m"])
    n = min(map(len, beliefs))
    assert not np.array_equal(beliefs[0][:n], beliefs[1][:n])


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


# -- scoring -------------------------------------------------------------------------------------------
def test_the_true_error_counts_the_distance_past_a_segments_end():
    """A swimmer carried along the line far past the end of the path is far from it, not on it."""
    path = scenario("straight", 1.0)
    log = FollowLog(primitives=[{"name": "translate", "t_start_s": 0.0, "t_end_s": 2.0, "segment": 0}])
    t = np.array([0.0, 1.0, 2.0])
    pose = np.array([[0.5, 0.1, 0.0], [1.0, 0.0, 0.0], [795.0, 0.0, 0.0]])
    error, segment = true_errors(path, log, t, pose)
    np.testing.assert_allclose(error, [0.1, 0.0, 794.0])
    assert list(segment) == [0, 0, 0]


def swaying_run(offset_m: float, n: int = 6, period: float = 2.0):
    """Translations along x whose lateral position sways +-4 cm about ``offset_m`` (a pure wobble)."""
    t = np.linspace(0.0, n * period, n * 200 + 1)
    pose = np.c_[0.025 * t, offset_m + 0.04 * np.cos(2 * np.pi * t / period), np.zeros_like(t)]
    log = FollowLog(
        primitives=[
            {"name": "translate", "t_start_s": k * period, "t_end_s": (k + 1) * period, "segment": 0} for k in range(n)
        ]
    )
    return log, t, pose


def test_the_cycle_mean_error_cancels_the_wobble():
    log, t, pose = swaying_run(0.03)
    path = scenario("straight", 1.0)
    figures = score(path, log, t, measure_truth(path, log, t, pose), threshold_m=0.05, window_s=8.0)
    assert set(figures) == set(SCORE_KEYS)
    assert figures["max_abs_error_m"] == pytest.approx(0.07, abs=1e-4)  # 3 cm off, 4 cm of sway
    assert figures["max_abs_cycle_mean_error_m"] == pytest.approx(0.03, abs=1e-6)
    assert figures["mse_cycle_mean_m2"] == pytest.approx(0.03**2, rel=1e-6)
    assert figures["in_band_fraction"] == 1.0 and figures["window_drift_m"] == pytest.approx(0.0, abs=1e-9)


def test_the_audit_reports_an_event_that_was_due_and_did_not_fire():
    """Drifting away at 1 cm/s beyond a 5 cm band: an evaluation without an event is a miss, one with an
    event is not; inside the band and approaching, an event is spurious."""
    path = scenario("straight", 1.0)
    log, t, pose = swaying_run(0.0)
    pose[:, 1] += 0.01 * t  # leaving the path to the left
    log.evaluations = [{"t_s": 8.0, "segment": 0}, {"t_s": 10.0, "segment": 0}]
    log.events = [{"t_s": 10.0, "kind": "deviation"}]
    audit = audit_trigger(path, log, measure_truth(path, log, t, pose), threshold_m=0.05)
    assert audit == {"judged": 2, "missed_t_s": [8.0], "spurious_t_s": []}
    pose[:, 1] = 0.10 - 0.01 * t  # coming back
    assert audit_trigger(path, log, measure_truth(path, log, t, pose), threshold_m=0.05)["spurious_t_s"] == [10.0]
