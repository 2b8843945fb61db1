"""The event-triggered follower: trigger table, cadence, primitives run whole, the cycle-mean estimator (with
delay, noise and loss), the crab angle against a cross current, and on both plants the band, the paper's
qualitative results and a slow mocap.

The tests on the plants run each plant and path on its own mocap seed from ``SEEDS`` (``GROUP_SEEDS``, fixed,
in the test's id), so that the tests of one plant and path share their runs; the seed a documented exception
was measured on (4) is added where it is one. Every seed of the set was measured on every test; the numbers
in the docstrings are over all eight."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controllers.estimator import CycleMeanEstimator, cycle_mean_from_samples
from controllers.follower import EventTriggeredFollower, FollowLog, deviation_event
from controllers.path import scenario
from controllers.primitives import Primitive, candidate_gaits
from purcell_twin.runs.characterisation import library
from purcell_twin.runs.follow_run import run_follow
from purcell_twin.runs.follow_score import AUDIT_MARGIN_M, SCORE_KEYS, audit_trigger, measure_truth, score, true_errors
from purcell_twin.settings import config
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
        k = np.arange(1, n + 1)[:, None]
        carried = np.c_[self.current * duration_s * k / n, np.zeros(n)]
        self.poses.extend(compose(start, self.delta * k / n) + carried)
        self.times.extend(self.t + duration_s * k[:, 0] / n)
        self.t += duration_s

    def time_s(self):
        return self.t

    def pose(self):
        return self.poses[-1].copy()

    def trajectory(self):
        pose = np.array(self.poses)
        zeros = np.zeros((len(pose), 2))
        return Trajectory(np.array(self.times), pose, np.zeros_like(pose), zeros, zeros, 0.0, 0, 0.0)


def kinematic_follower(prototype, path="straight", drift=0.0, current=(0.0, 0.0), **follow):
    """A follower on a :class:`KinematicPlant` (characterised in still water, then put in ``current``, m/s)
    with a noiseless motion capture; the follower, the plant and the settings."""
    params = config.apply(
        prototype,
        dotted={**{f"follow.{k}": v for k, v in follow.items()}, "mocap.noise_m": 0.0, "mocap.noise_rad": 0.0},
    )
    f = params.follow
    plant = KinematicPlant(f.amplitude_rad, f.period_s, drift=drift)
    prims = library(plant, f.amplitude_rad, f.period_s)
    plant.current = np.array(current, dtype=float)
    follower = EventTriggeredFollower(
        f, scenario(path, f.path_length_m), prims, MotionCapture(params.mocap, plant.trajectory)
    )
    return follower, plant, f


def kinematic_run(prototype, path="straight", drift=0.0, **follow):
    follower, plant, f = kinematic_follower(prototype, path, drift, **follow)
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


@pytest.mark.parametrize("n", [2, 3, 4])
def test_primitives_run_whole_and_the_trigger_is_evaluated_every_n_translations(prototype, n):
    """The paper's trigger (no anticipation) on a swimmer that drifts: every primitive runs its whole period
    after the previous one; the evaluations come exactly at the end of every n-th translation in a row
    (counted here from the primitives, afresh after each evaluation and each correction's rotations), and
    the drift is caught by a deviation event."""
    log, f = kinematic_run(prototype, drift=0.03, eval_every=n, anticipate=False)
    starts = np.array([p["t_start_s"] for p in log.primitives])
    ends = np.array([p["t_end_s"] for p in log.primitives])
    np.testing.assert_allclose(ends - starts, f.period_s)  # every primitive ran to its end
    np.testing.assert_allclose(starts[1:], ends[:-1])  # none started before the previous one ended
    due, in_a_row = [], 0
    for p in log.primitives:
        in_a_row = in_a_row + 1 if p["name"] == "translate" else 0
        if in_a_row == n:
            due.append(p["t_end_s"])
            in_a_row = 0
    assert len(due) >= 3
    np.testing.assert_allclose([e["t_s"] for e in log.evaluations], due, rtol=0, atol=1e-9)
    assert "deviation" in [e["kind"] for e in log.events]  # the drift was caught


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


@pytest.fixture(scope="module")
def still_water_follower(prototype):
    return kinematic_follower(prototype)[0]


@pytest.mark.parametrize("ground_deg", [0.0, 45.0, 120.0, -100.0])
@pytest.mark.parametrize("drift", [(0.004, -0.007), (-0.01, 0.003), (0.0, 0.012)])
def test_the_course_through_the_water_makes_good_the_ground_course(still_water_follower, ground_deg, drift):
    """The crab angle: swum at the translation's speed (2.5 cm/s) along the course the follower computes
    against a measured drift, the swimmer's velocity over the ground, the vector sum of the two, points along
    the ground course asked (to round-off) and forward; with no drift it swims the ground course itself."""
    follower = still_water_follower
    speed, ground = follower.swim_speed_mps(), math.radians(ground_deg)
    along, left = np.array([math.cos(ground), math.sin(ground)]), np.array([-math.sin(ground), math.cos(ground)])
    follower.estimator.drift_mps = np.array(drift)
    course = follower._course_for(ground)
    over_ground = speed * np.array([math.cos(course), math.sin(course)]) + drift
    assert abs(over_ground @ left) < 1e-15 and over_ground @ along > 0
    assert math.sin(course - ground) * (drift @ left) < 0  # turned into the drift (every case here has some across)
    follower.estimator.drift_mps = np.zeros(2)
    assert follower._course_for(ground) == pytest.approx(ground, abs=1e-15)


def test_a_cross_drift_faster_than_the_swimmer_is_met_square_on(still_water_follower):
    """No course makes good the ground course against a cross drift faster than the swimmer (3 against
    2.5 cm/s): it swims square to its ground course, straight into the drift, and loses the least ground."""
    follower, ground = still_water_follower, math.radians(30.0)
    follower.estimator.drift_mps = 0.03 * np.array([-math.sin(ground), math.cos(ground)])  # to the left
    assert follower._course_for(ground) == pytest.approx(ground - math.pi / 2, abs=1e-12)
    follower.estimator.drift_mps = -follower.estimator.drift_mps
    assert follower._course_for(ground) == pytest.approx(ground + math.pi / 2, abs=1e-12)


def test_a_kinematic_swimmer_crabs_into_a_cross_current_and_keeps_its_band(prototype):
    """The inclined path (45 deg) with a 1 cm/s current square to it, to its left, on a swimmer characterised
    in still water (2.5 cm/s): the follower measures the current and heads into it by the crab angle
    asin(1 / 2.5) = 23.6 deg, so its ground track runs along the path: the true |e| stays inside the band
    (measured: at most 7.3 cm, with no deviation event; with the crab angle's sign flipped the swimmer heads
    23.6 deg to the other side of the path, and |e| reaches 92 cm over 7 deviation events). Its course at
    the end is the crab course within the corrector's stopping rule, half a rotation (0.075 rad; measured
    0.074)."""
    heading = math.pi / 4
    current = 0.01 * np.array([-math.sin(heading), math.cos(heading)])
    follower, plant, f = kinematic_follower(prototype, "inclined", current=current)
    log = follower.run(plant, (0.0, 0.0, 0.0))
    assert log.reached_end
    np.testing.assert_allclose(follower.estimator.drift_mps, current, atol=1e-9)
    traj = plant.trajectory()
    first = next(p["t_start_s"] for p in log.primitives if p["name"] == "translate")
    error = (-math.sin(heading) * traj.pose[:, 0] + math.cos(heading) * traj.pose[:, 1])[traj.t >= first]
    assert np.max(np.abs(error)) <= f.threshold_m
    crab = heading - math.asin(0.01 / follower.swim_speed_mps())
    half_rotation = abs(follower.primitives["rotate_left"].net[2]) / 2
    assert abs(follower.course_rad() - crab) <= half_rotation + 1e-9


# -- both plants ---------------------------------------------------------------------------------------
SEEDS = (0, 1, 2, 3, 4, 5, 6, 7)
CASES = {"case 1": 0.10, "case 2": 0.20}
GROUP_SEEDS = {  # the mocap seed of each plant and path: fixed, one of its own each, shared by its tests' runs
    ("analytic", "straight"): 0,
    ("analytic", "inclined"): 1,
    ("analytic", "combined"): 2,
    ("twin", "straight"): 3,
    ("twin", "inclined"): 5,
    ("twin", "combined"): 6,
}
RUNS: dict = {}


def on(plant: str, path: str, seed: int | None = None):
    """A test case: ``plant`` and ``path`` on the mocap seed of their group (or ``seed``), in the xdist
    group that keeps their runs on one worker."""
    seed = GROUP_SEEDS[(plant, path)] if seed is None else seed
    return pytest.param(
        plant, path, seed, marks=pytest.mark.xdist_group(f"{plant}-{path}"), id=f"{path}-{plant}-seed{seed}"
    )


PLANT_PATHS = [on(plant, path) for plant, path in GROUP_SEEDS]


def follow(plant: str, path: str, seed: int, open_loop: bool = False, series: bool = False, **dotted):
    """A path-following run on mocap seed ``seed``, cached."""
    dotted = {"mocap.seed": seed, "follow.threshold_m": CASES["case 1"], **dotted}
    key = (plant, path, open_loop, tuple(sorted(dotted.items())))
    if key not in RUNS:
        params = config.load(
            dotted={"follow.path": path, "follow.open_loop": open_loop, "follow.plant": plant, **dotted}
        )
        RUNS[key] = run_follow(params)
    return RUNS[key] if series else RUNS[key][0]


def corrections(s: dict) -> int:
    """Events that turn the swimmer toward its path."""
    return s["events_by_kind"]["deviation"] + s["events_by_kind"]["anticipated"]


@pytest.mark.slow
@pytest.mark.parametrize(
    "plant, path, seed", [*PLANT_PATHS, on("analytic", "inclined", 4), on("analytic", "combined", 4)]
)
@pytest.mark.parametrize("case", CASES)
def test_the_follower_keeps_its_band(plant, path, seed, case):
    """After the first alignment the true cycle-mean |e| stays within e_th plus one evaluation window's drift
    for 90 % of the run and never beyond 1.5 e_th, and no event the truth called for was missed. Measured on
    every seed of the set: 100 % of the time within e_th plus the drift, the largest |e| 1.21 e_th (case 1,
    the analytic straight path) and 1.16 e_th (case 2, the analytic inclined path on seed 2), at least one
    evaluation judged, none missed."""
    threshold = CASES[case]
    s = follow(plant, path, seed, **{"follow.threshold_m": threshold})
    assert s["reached_end"]
    assert s["in_band_and_drift_fraction"] >= 0.9
    assert s["max_abs_cycle_mean_error_m"] <= 1.5 * threshold
    audit = s["trigger_audit"]
    assert audit["judged"] >= 1 and audit["missed_t_s"] == [], audit


@pytest.mark.slow
@pytest.mark.parametrize("plant, path, seed", [c for c in PLANT_PATHS if c.values[:2] != ("analytic", "combined")])
def test_the_lower_threshold_gives_the_lower_mse_and_at_least_as_many_corrections(plant, path, seed):
    """The paper's qualitative result, on the true trajectory and on its cycle mean, where case 2 leaves case
    1's band by more than the audit's margin (measured: 15.5 to 21.0 cm here), so that case 1 has something
    to correct. Corrections are counted as events that turn the swimmer (deviation and anticipated): the
    rotation primitives they take also grow with how late a correction comes (the twin's straight path:
    case 1 corrects once with 2 rotations, case 2 once, later, with 3). Measured on every seed where case 2
    leaves the band so: case 2's MSE 1.76 to 3.7 times case 1's."""
    one, two = (follow(plant, path, seed, **{"follow.threshold_m": th}) for th in CASES.values())
    assert two["max_abs_cycle_mean_error_m"] >= CASES["case 1"] + AUDIT_MARGIN_M
    assert one["mse_m2"] < two["mse_m2"] and one["mse_cycle_mean_m2"] < two["mse_cycle_mean_m2"]
    assert corrections(one) >= corrections(two)


@pytest.mark.slow
@pytest.mark.parametrize("plant, path, seed", [on("analytic", "combined"), on("analytic", "inclined", 4)])
def test_where_case_2_only_skims_case_1s_band_case_1_keeps_as_close(plant, path, seed):
    """Case 2's run peaks within the audit's margin of case 1's band (measured: 10.4 cm on the analytic
    combined path, 9.5 cm on the inclined one on seed 4), where whether case 1 corrects is the noise's call
    and a correction that was not needed costs MSE (inclined, seed 4: 32.8 against 29.0 cm^2): case 1 reaches
    the end within that margin of its band too (measured: 8.8 and 11.8 cm), with at least as many
    corrections."""
    one, two = (follow(plant, path, seed, **{"follow.threshold_m": th}) for th in CASES.values())
    assert two["max_abs_cycle_mean_error_m"] < CASES["case 1"] + AUDIT_MARGIN_M
    assert one["reached_end"] and one["max_abs_cycle_mean_error_m"] < CASES["case 1"] + AUDIT_MARGIN_M
    assert corrections(one) >= corrections(two)


@pytest.mark.slow
@pytest.mark.parametrize("plant, path, seed", [on("analytic", "combined", 4)])
def test_a_run_that_never_nears_either_band_is_the_same_at_both_thresholds(plant, path, seed):
    """The analytic combined path on seed 4 keeps within 6.0 cm of the path (measured) at either threshold:
    no threshold makes a difference, so both runs are the same, event for event, to the last pose."""
    one, two = (follow(plant, path, seed, **{"follow.threshold_m": th}) for th in CASES.values())
    assert one["max_abs_cycle_mean_error_m"] < CASES["case 1"]
    assert one["events"] == two["events"] and one["final_pose"] == two["final_pose"]
    assert corrections(one) == corrections(two) == 0


def cross_current(path: str, speed: float = 0.01) -> dict:
    """A current square to the path's (first) direction, to its left."""
    heading = scenario(path, 1.5).heading(0)
    return {"fluid.current_x_mps": -speed * math.sin(heading), "fluid.current_y_mps": speed * math.cos(heading)}


@pytest.mark.slow
@pytest.mark.parametrize("plant, path, seed", [*PLANT_PATHS, on("twin", "inclined", 4)])
@pytest.mark.parametrize("current", [False, True], ids=["still", "cross_current"])
def test_closed_loop_beats_open_loop(plant, path, seed, current):
    """The prototype's imperfections (motor spread, off-centre contents, a rear link 2 degrees off) make
    the open loop veer off, by more than the audit's margin beyond case 1's band (measured: at least 18.2 cm
    in still water, 15.6 cm under the current); a 1 cm/s current square to the path pushes it further. The
    closed loop keeps the cycle mean closer to the path; in still water its MSE is also at most 2/3 of the
    open loop's (measured: at most 1/1.76). Under the current the MSE is not always lower: on the twin's
    inclined path, seed 4, case 1 peaks at 14.0 cm against the open loop's 15.6 but its corrections cost
    54.8 against 50.4 cm^2. The one seed where an open loop stays inside the band (the analytic inclined
    path in still water on seed 4: 9.5 cm) leaves nothing to beat and is not a case here."""
    extra = cross_current(path) if current else {}
    closed, opened = follow(plant, path, seed, **extra), follow(plant, path, seed, open_loop=True, **extra)
    assert closed["reached_end"]
    assert opened["n_rotation_primitives"] > 0 or path == "straight"  # the same initial alignment
    assert [e["kind"] for e in opened["events"]] == ["segment"]
    assert opened["max_abs_cycle_mean_error_m"] > CASES["case 1"] + AUDIT_MARGIN_M
    assert closed["max_abs_cycle_mean_error_m"] < opened["max_abs_cycle_mean_error_m"]
    if not current:  # chosen by the parameter: the claim on the MSE is the still water's
        assert opened["mse_m2"] >= 1.5 * closed["mse_m2"]


@pytest.mark.slow
@pytest.mark.parametrize("plant, path, seed", [c for c in PLANT_PATHS if c.values[0] == "twin"])
@pytest.mark.parametrize("delay", [2.0, 3.0])
def test_a_late_lossy_mocap_reaches_the_end_without_a_limit_cycle(plant, path, seed, delay):
    """Samples 2-3 s late (one to one and a half primitives) and 30 % of them lost: the follower predicts
    through the primitives not observed yet, and every correction turns one way. Measured on every seed:
    -4 to +2 rotation primitives against the prompt mocap's, 27.6 to 32.2 % of the samples lost."""
    s, series = follow(plant, path, seed, series=True, **{"mocap.delay_s": delay, "mocap.loss": 0.3})
    assert s["reached_end"]
    assert_no_alternating_rotations([{"name": str(n)} for n in series["primitive_name"]])
    prompt = follow(plant, path, seed)
    assert s["n_rotation_primitives"] <= prompt["n_rotation_primitives"] + 4
    assert 0.25 < s["mocap"]["lost"] / s["mocap"]["captured"] < 0.35


@pytest.mark.slow
@pytest.mark.xdist_group("twin-straight-noisy")
@pytest.mark.parametrize("seed", SEEDS)
def test_the_estimate_follows_the_truth_through_noise_delay_and_loss(seed):
    """1 cm of noise, a 2 s delay and 30 % loss: at every evaluation the follower's e is within the audit's
    margin (2 cm, the estimator error the audit allows for) of the true cycle mean's (measured on every seed
    of the set: 0.41 to 1.17 cm), and the next seed gives a different belief (the samples are used)."""
    mocap = {"mocap.noise_m": 0.01, "mocap.delay_s": 2.0, "mocap.loss": 0.3}
    s, series = follow("twin", "straight", seed, series=True, **mocap)
    evaluations = np.array([e["t_s"] for e in s["evaluations"]])
    believed = np.array([e["error_m"] for e in s["evaluations"]])
    truth = np.interp(evaluations, series["t"], series["error_cycle_mean_m"])
    assert len(evaluations) >= 4 and np.max(np.abs(believed - truth)) < AUDIT_MARGIN_M
    other = follow("twin", "straight", SEEDS[(SEEDS.index(seed) + 1) % len(SEEDS)], series=True, **mocap)[1]
    n = min(len(series["estimate_error_m"]), len(other["estimate_error_m"]))
    assert not np.array_equal(series["estimate_error_m"][:n], other["estimate_error_m"][:n])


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
    figures = score(path, log, t, measure_truth(path, log, t, pose), threshold_m=0.05, window_s=8.0, first=0.0)
    assert set(figures) == set(SCORE_KEYS)
    assert figures["max_abs_error_m"] == pytest.approx(0.07, abs=1e-4)  # 3 cm off, 4 cm of sway
    assert figures["max_abs_cycle_mean_error_m"] == pytest.approx(0.03, abs=1e-6)
    assert figures["mse_cycle_mean_m2"] == pytest.approx(0.03**2, rel=1e-6)
    assert figures["rms_cycle_mean_error_m"] == pytest.approx(0.03, rel=1e-6)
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
