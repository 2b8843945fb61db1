"""Steering while swimming (follow.correction = steer): the family chains through one shape and turns both ways,
the follower reaches every path's end steering more than it rotates, the current is measured from the drift,
and the steering is what keeps the band (the straight gait alone does not)."""

from __future__ import annotations

import math
import pathlib
import tomllib

import numpy as np
import pytest

from controllers.follower import STEER_ROTATE_RAD, EventTriggeredFollower
from controllers.gaits import PolygonGait, bisquare_corners, reverse
from controllers.path import Path
from controllers.primitives import STEERING_PREFIX, Primitive, candidate_gaits, steering_anchor
from purcell_twin.runs import follow_run
from purcell_twin.runs.characterisation import library, measured
from purcell_twin.runs.follow_run import run_follow
from purcell_twin.runs.gait_runs import make_plant
from purcell_twin.settings import config
from twin.errors import ConfigError
from twin.se2 import compose, relative, wrap

STEER = {"follow.correction": "steer"}
ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def family():
    f = config.load(dotted=STEER).follow
    loops = (f.turn_left_fourier, f.turn_right_fourier)
    return library(make_plant(config.load(), "twin"), f.amplitude_rad, f.primitive_period_s, "steer", loops)


@pytest.mark.xdist_group("steering-family")  # one worker characterises the family for all three
def test_the_family_chains_through_one_shape_and_turns_both_ways_without_swimming_sideways(family):
    """Every member starts at the steering anchor (-A, 0); on the twin at follow.steer_period_s the family turns
    from below -0.15 to above +0.15 rad per cycle (measured: -0.18 to +0.22); the members turning at most 0.1 rad per
    cycle off the straight gait keep at least 95 % of its distance per cycle (measured: 97-108 %); and every member
    moves within 10 degrees of the straight gait's direction (measured: 7.6 degrees at most; narrowing the rear
    joint's range instead moves it 22-54 degrees), so that a member turns the swimmer without carrying it
    sideways."""
    a = config.load().follow.amplitude_rad
    straight = family["translate"]
    assert all(np.allclose(p.gait.start, steering_anchor(a)) for p in family.values())
    turns = {name: float(p.net[2]) for name, p in family.items() if name.startswith(STEERING_PREFIX)}
    assert min(turns.values()) < -0.15 and max(turns.values()) > 0.15
    step = float(np.linalg.norm(straight.net[:2]))
    for name, turn in turns.items():
        if abs(turn - straight.net[2]) <= 0.1:
            assert np.linalg.norm(family[name].net[:2]) >= 0.95 * step, name
    direction = math.atan2(straight.net[1], straight.net[0])
    for name in turns:
        off = math.atan2(family[name].net[1], family[name].net[0]) - direction
        assert abs(math.degrees(off)) < 10.0, name


@pytest.mark.xdist_group("steering-family")  # one worker characterises the family for all three
def test_steerings_rotations_turn_twice_as_fast_as_the_bisquare_nearly_on_the_spot(family):
    """The rotations on the spot (follow.turn_left_fourier and turn_right_fourier, entered at the anchor) turn each
    way at least twice as much per cycle as the bi-square entered there at the same period, and move at most 2.5 cm
    a cycle, less than half the straight gait's step (measured on the twin at 1.5 s: +0.33 and -0.28 rad against
    the bi-square's +0.12 and -0.12, moving 1.8 and 0.4 cm against its 0.2-0.4 and the straight gait's 6.1)."""
    a = config.load().follow.amplitude_rad
    period = family["translate"].period_s
    eight = np.roll(bisquare_corners(a), -7, axis=0)  # the paper's rotation, through the anchor
    bisquare = measured(
        make_plant(config.load(), "twin"), {"a": PolygonGait(eight, period), "b": PolygonGait(reverse(eight), period)}
    )
    bisquare_turn = max(abs(float(p.net[2])) for p in bisquare.values())
    step = float(np.linalg.norm(family["translate"].net[:2]))
    for name, sense in (("rotate_left", 1.0), ("rotate_right", -1.0)):
        rotation = family[name]
        assert np.allclose(rotation.gait.start, steering_anchor(a)), name
        assert sense * float(rotation.net[2]) >= 2 * bisquare_turn, (name, rotation.net, bisquare_turn)
        moved = float(np.linalg.norm(rotation.net[:2]))
        assert moved <= 0.025 and moved < 0.5 * step, (name, moved)


@pytest.mark.xdist_group("steering-family")  # one worker characterises the family for all three
def test_each_cycle_is_predicted_from_the_gait_before_it(family):
    """A sequence of the straight gait, the family and both rotations on the twin: each cycle's net motion is its
    profile after the gait before it (Primitive.after) within 2.5 cm and 0.08 rad, under a third of what the steady
    profiles miss by (measured: 1.8 cm and 0.052 rad, the gait two back still showing, against 5.4 cm and 0.30 rad);
    and from each true cycle mean the next is Primitive.mean_step_to away within 1.5 cm and 0.05 rad, where two half
    steps miss by over 2 cm and 0.5 rad, the gaits' mean poses differing (measured: 1.1 cm and 0.029 rad against
    2.9 cm and 0.72 rad)."""
    names = ["translate", "translate", "rotate_left", "rotate_left", "translate", "narrow_lower_0.50",
             "narrow_upper_0.50", "rotate_right", "translate", "narrow_upper_0.20", "narrow_upper_0.20",
             "rotate_left", "rotate_right", "narrow_lower_0.10", "translate"]  # fmt: skip
    plant = make_plant(config.load(), "twin")
    plant.reset(shape=family[names[0]].gait.start)
    ends = [0.0]
    for name in names:
        plant.set_reference(family[name].gait)
        plant.advance(family[name].period_s)
        ends.append(plant.time_s())
    traj = plant.trajectory()
    k = [int(np.argmin(np.abs(traj.t - end))) for end in ends]
    nets = [relative(traj.pose[i], traj.pose[j]) for i, j in zip(k, k[1:])]
    means = [
        np.trapezoid(traj.pose[i : j + 1], traj.t[i : j + 1], axis=0) / (traj.t[j] - traj.t[i])
        for i, j in zip(k, k[1:])
    ]

    def worst(misses) -> tuple[float, float]:
        misses = np.array(misses)
        return float(np.max(np.hypot(misses[:, 0], misses[:, 1]))), float(np.max(np.abs(misses[:, 2])))

    after = [family[names[0]]] + [family[b].after(a) for a, b in zip(names, names[1:])]
    by_pair = worst([net - p.net for net, p in zip(nets[1:], after[1:])])
    steady = worst([net - family[name].net for net, name in zip(nets[1:], names[1:])])
    assert by_pair[0] <= 0.025 and by_pair[1] <= 0.08, by_pair
    assert by_pair[0] < steady[0] / 3 and by_pair[1] < steady[1] / 3, (by_pair, steady)
    exact = worst([compose(m, a.mean_step_to(b)) - n for m, n, a, b in zip(means, means[1:], after, after[1:])])
    halves = worst(
        [compose(compose(m, a.half_step), b.half_step) - n for m, n, a, b in zip(means, means[1:], after, after[1:])]
    )
    assert exact[0] <= 0.015 and exact[1] <= 0.05, exact
    assert halves[0] > 0.02 and halves[1] > 0.5, halves


def test_two_rotations_that_turn_the_same_way_are_refused():
    """Given the left loop for both rotations, steering's library refuses them in one line naming both parameters
    (one would otherwise be the right rotation while it turns left)."""
    f = config.load(dotted=STEER).follow
    with pytest.raises(ConfigError, match="follow.turn_left_fourier and follow.turn_right_fourier must turn left"):
        library(
            make_plant(config.load(), "twin"), f.amplitude_rad, f.steer_period_s, "steer", (f.turn_left_fourier,) * 2
        )


def test_the_default_rotations_are_the_ones_gait_design_found():
    """The defaults of follow.turn_left_fourier and turn_right_fourier are examples/turns/turns.toml,
    which scripts/gait_design.py turns writes: one source for the loops."""
    shipped = tomllib.loads((ROOT / "examples" / "turns" / "turns.toml").read_text())["follow"]
    f = config.load().follow
    for name in ("turn_left_fourier", "turn_right_fourier"):
        np.testing.assert_array_equal(np.array(getattr(f, name)), np.array(shipped[name]), err_msg=name)


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])
@pytest.mark.parametrize("path", ["straight", "inclined", "combined"])
def test_in_still_water_steering_keeps_1_cm_with_under_07x_rotates_mse_and_is_no_slower(path, seed):
    """The still-water target on two motion-capture seeds: steering reaches the end with a cycle-mean RMS error
    (after the first 10 s) of at most 1 cm (the target is 2 cm; 1 cm is what the measured figures allow, and it fails
    with two half steps between cycle means, 1.2-2.0 cm), an MSE of at most 0.7x rotate's in both cases, and no
    later than rotate in either case; and it steers more cycles than it rotates on the spot. Steering swims at
    follow.steer_period_s (1.5 s), rotate at follow.period_s (2 s), so the MSE is also held against rotate run at
    steering's period, where the shorter cycle does not favour steering. Measured on the twin, seeds 0 and 1: RMS
    0.4-0.7 cm; MSE 8.0-8.8 cm² against rotate's 34.9-107.2 (49.5-155.5 at 1.5 s); the end in 37.5-42 s against
    54-82 s (37.5-61.5 s at 1.5 s); 20-23 steering cycles against 1-4 rotations."""
    steer, _ = run_follow(config.load(dotted={**STEER, "follow.path": path, "mocap.seed": seed}))
    assert steer["reached_end"] and steer["correction"] == "steer"
    assert steer["rms_cycle_mean_error_m"] <= 0.01
    assert steer["n_steering_primitives"] > steer["n_rotation_primitives"]
    steer_period = config.load(dotted=STEER).follow.steer_period_s
    for threshold in (0.10, 0.20):
        dotted = {"follow.path": path, "mocap.seed": seed, "follow.threshold_m": threshold}
        rotate, _ = run_follow(config.load(dotted=dotted))
        assert steer["mse_m2"] <= 0.7 * rotate["mse_m2"], threshold
        assert steer["time_to_end_s"] <= rotate["time_to_end_s"] + 1e-6, threshold
        alike, _ = run_follow(config.load(dotted={**dotted, "follow.period_s": steer_period}))
        assert steer["mse_m2"] <= 0.7 * alike["mse_m2"], threshold


def current_run(path: str, toward_deg: float | None, seed: int, **dotted) -> dict:
    """Steering on ``path`` in a 1 cm/s current toward ``toward_deg`` from world x (still water for None), with
    further ``dotted`` overrides."""
    toward = 0.0 if toward_deg is None else math.radians(toward_deg)
    speed = 0.0 if toward_deg is None else 0.01
    water = {"fluid.current_x_mps": speed * math.cos(toward), "fluid.current_y_mps": speed * math.sin(toward)}
    return run_follow(config.load(dotted={**STEER, "follow.path": path, "mocap.seed": seed, **water, **dotted}))[0]


def assert_current_targets(carried: dict, still: dict) -> None:
    """The current target on a run in a current and the same run in still water: after the first 10 s the cycle
    mean's RMS error is at most 3 cm and its largest at most 10 cm, corners included, and the end is reached within
    1.5x the still-water time."""
    assert carried["reached_end"] and still["reached_end"]
    assert carried["rms_cycle_mean_error_m"] <= 0.03, carried["rms_cycle_mean_error_m"]
    assert carried["max_abs_cycle_mean_error_m"] <= 0.10, carried["max_abs_cycle_mean_error_m"]
    assert carried["time_to_end_s"] <= 1.5 * still["time_to_end_s"], (carried["time_to_end_s"], still["time_to_end_s"])


@pytest.mark.parametrize(
    "path, toward_deg, seed",
    [("combined", 135.0, 3), pytest.param("combined", 0.0, 2, marks=pytest.mark.slow)],
)
def test_in_a_current_steering_keeps_3_cm_rms_and_10_cm_and_ends_within_15x(path, toward_deg, seed):
    """The current target on runs of scripts/follow_table.py's grid (three paths, eight directions, seeds 0-3): one
    across the combined path's first leg (which heads 45 deg, the second 0 deg) and partly against its second, where
    the exact step between cycle means matters most (3.6 cm RMS with two half steps); in the slow set, one along its
    second leg (and the straight path across, in the drift's test). Measured over all 96: RMS 0.1-1.7 cm, the
    largest 7.7 cm, the end within 1.32x. Events are still logged where the paper's condition holds: at a 3 cm
    threshold the same run logs deviation events, and the audit against the truth finds none missed or spurious
    (measured on combined, 135 deg, seed 3: 2 events, 4 evaluations judged)."""
    assert_current_targets(current_run(path, toward_deg, seed), current_run(path, None, seed))
    logged = current_run(path, toward_deg, seed, **{"follow.threshold_m": 0.03})
    audit = logged["trigger_audit"]
    assert logged["events_by_kind"]["deviation"] >= 1 and audit["judged"] >= 1, audit
    assert audit["missed_t_s"] == [] and audit["spurious_t_s"] == [], audit


@pytest.mark.slow
@pytest.mark.parametrize("toward_deg", [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0])
@pytest.mark.parametrize("path", ["straight", "inclined", "combined"])
def test_in_a_current_from_any_of_eight_directions_steering_meets_the_target(path, toward_deg):
    """The current target on every path and direction of the grid, on seed 1."""
    assert_current_targets(current_run(path, toward_deg, 1), current_run(path, None, 1))


def test_runs_that_share_a_plant_share_one_characterisation(monkeypatch):
    """A run whose plant and gaits are the last run's (another path, current or motion-capture seed) reuses its
    library and gives what a library characterised anew gives, to the last bit; a plant parameter changed (the
    motors' voltage) characterises anew. On rotate's library, which takes a tenth of steering's time to make."""
    calls = []
    real = follow_run.library

    def counted(*args):
        calls.append(args)
        return real(*args)

    monkeypatch.setattr(follow_run, "library", counted)
    short = {"follow.time_limit_s": 6.0}
    other = {**short, "follow.path": "inclined", "fluid.current_y_mps": 0.01, "mocap.seed": 3}
    run_follow(config.load(dotted={**short, "follow.path": "straight"}))
    reused, _ = run_follow(config.load(dotted=other))
    assert len(calls) == 1
    follow_run.forget_library()
    fresh, _ = run_follow(config.load(dotted=other))
    assert len(calls) == 2
    assert {k: v for k, v in reused.items() if k != "wall_time_s"} == {
        k: v for k, v in fresh.items() if k != "wall_time_s"
    }
    run_follow(config.load(dotted={**other, "motor.voltage_v": 5.0}))
    assert len(calls) == 3


def test_a_run_characterises_and_runs_its_primitives_at_its_corrections_period():
    """Steering's gaits last follow.steer_period_s, rotate's follow.period_s, and each run's characterisation time
    says so; setting the other correction's period changes nothing."""
    for correction, own, other in (("steer", "steer_period_s", "period_s"), ("rotate", "period_s", "steer_period_s")):
        dotted = {"follow.correction": correction, "follow.path": "straight", "follow.time_limit_s": 12.0}
        base, series = run_follow(config.load(dotted={**dotted, f"follow.{own}": 1.25}))
        durations = np.diff(np.r_[series["primitive_start_t"], base["sim_time_s"]])
        np.testing.assert_allclose(durations, 1.25, atol=1e-9)
        moved, _ = run_follow(config.load(dotted={**dotted, f"follow.{own}": 1.25, f"follow.{other}": 1.75}))
        assert moved["final_pose"] == base["final_pose"], correction
        assert moved["characterisation_sim_time_s"] == base["characterisation_sim_time_s"], correction


@pytest.mark.parametrize("path", ["straight", "combined"])
def test_with_a_late_lossy_motion_capture_no_rotation_is_decided_on_an_unobserved_one(path):
    """The motion capture 2 s late and 30 % lost: steering reaches the end, and no rotation on the spot follows
    another before that one has been observed, so no two run in a row and none is reversed at once (without the
    rule the start runs two in a row: R R on the straight path, L L R R on the combined one). Measured: the end in
    39 and 45 s, 1 and 4 rotations, RMS 1.3 and 3.3 cm."""
    dotted = {**STEER, "follow.path": path, "mocap.delay_s": 2.0, "mocap.loss": 0.3}
    summary, series = run_follow(config.load(dotted=dotted))
    assert summary["reached_end"]
    names = list(series["primitive_name"])
    rotating = [n.startswith("rotate_") for n in names]
    assert any(rotating)
    assert not any(a and b for a, b in zip(rotating, rotating[1:])), names
    assert summary["rms_cycle_mean_error_m"] <= 0.05


def test_the_current_is_measured_from_the_drift_on_a_straight_run(monkeypatch):
    """The straight path with a 1 cm/s current across it: the estimator's drift, averaged over the run's second
    half, is the current within 0.05 cm/s in each axis; in still water it is zero within 0.05 cm/s. Measured: 0.017
    and 0.990 cm/s for 0 and 1; 0.019 and -0.006 cm/s. With the steady profiles and two half steps for the cycle
    means, still water's own was 0.31 cm/s: the gaits, chained, do not move as they do repeated. The run in the
    current also meets the current target (assert_current_targets; measured: RMS 0.7 cm, the largest 2.1 cm)."""
    choose = follow_run.EventTriggeredFollower.steering_choice

    runs = {}

    def second_half_drift(current: tuple[float, float]) -> np.ndarray:
        seen = []

        def watched(follower):
            seen.append(follower.estimator.drift_mps.copy())
            return choose(follower)

        monkeypatch.setattr(follow_run.EventTriggeredFollower, "steering_choice", watched)
        water = {"fluid.current_x_mps": current[0], "fluid.current_y_mps": current[1]}
        runs[current], _ = run_follow(config.load(dotted={**STEER, "follow.path": "straight", **water}))
        return np.mean(seen[len(seen) // 2 :], axis=0)

    for current in ((0.0, 0.01), (0.0, 0.0)):
        np.testing.assert_allclose(second_half_drift(current), current, atol=0.0005)
    assert_current_targets(runs[(0.0, 0.01)], runs[(0.0, 0.0)])


def test_without_the_family_the_straight_gait_alone_does_not_keep_the_band(monkeypatch):
    """A 1 cm/s current across the straight path: with the family (and the rotations on the spot) the cycle mean
    keeps within 6 cm (measured 1.4 cm); with the straight gait alone it is carried off (measured 1.5 m in 60 s)."""
    dotted = {**STEER, "follow.path": "straight", "fluid.current_y_mps": -0.01, "follow.time_limit_s": 60.0}
    steered, _ = run_follow(config.load(dotted=dotted))
    real = follow_run.library

    def straight_only(*args):
        return {"translate": real(*args)["translate"]}

    monkeypatch.setattr(follow_run, "library", straight_only)
    follow_run.forget_library()  # characterised anew, with the straight gait alone
    unsteered, _ = run_follow(config.load(dotted=dotted))
    assert unsteered["n_steering_primitives"] == 0
    assert steered["max_abs_cycle_mean_error_m"] < 0.06
    assert unsteered["max_abs_cycle_mean_error_m"] > 2 * steered["max_abs_cycle_mean_error_m"]
    assert math.isfinite(unsteered["max_abs_cycle_mean_error_m"])


def uniform_primitive(name: str, net, period_s: float = 2.0) -> Primitive:
    """A primitive moving and turning uniformly over its cycle by ``net`` (dx m, dy m, dtheta rad)."""
    t = np.linspace(0.0, period_s, 21)
    gait = candidate_gaits(1.0, period_s)["square_ccw"]
    return Primitive(name, gait, t, np.outer(t / period_s, net))


@pytest.mark.parametrize("corner_deg", [90.0, -60.0, 135.0])
@pytest.mark.parametrize("drift_deg", [0.0, 90.0, 200.0])
def test_a_corner_is_turned_where_the_drift_carries_the_swimmer_onto_the_next_segment(corner_deg, drift_deg):
    """Steering rotates on the spot through a corner's turn but its last STEER_ROTATE_RAD; it switches segment
    where the measured drift, acting for that rotation's time, carries the swimmer onto the next segment's line.
    With a family turning too fast to need a circle (50 rad per cycle), the point the switch leaves the swimmer at,
    carried on, is on that line to 1 mm (the clip at half a segment does not bind here)."""
    straight = (0.06, 0.0, 0.0)
    primitives = {
        "translate": uniform_primitive("translate", straight),
        f"{STEERING_PREFIX}upper_0.50": uniform_primitive(f"{STEERING_PREFIX}upper_0.50", (0.06, 0.0, -50.0)),
        f"{STEERING_PREFIX}lower_0.50": uniform_primitive(f"{STEERING_PREFIX}lower_0.50", (0.06, 0.0, 50.0)),
        "rotate_left": uniform_primitive("rotate_left", (0.0, 0.0, 0.14)),
        "rotate_right": uniform_primitive("rotate_right", (0.0, 0.0, -0.14)),
    }
    turn = math.radians(corner_deg)
    path = Path(np.array([[0.0, 0.0], [1.0, 0.0], [1.0 + math.cos(turn), math.sin(turn)]]))
    settings = config.load(dotted=STEER).follow
    follower = EventTriggeredFollower(settings, path, primitives, mocap=None)
    drift = 0.005 * np.array([math.cos(math.radians(drift_deg)), math.sin(math.radians(drift_deg))])
    follower.estimator.drift_mps, follower.segment = drift, 0
    course = [follower._course_for(path.heading(i)) for i in (0, 1)]
    rotating = float(abs(wrap(course[1] - course[0]))) - STEER_ROTATE_RAD
    assert rotating > 0
    switch = path.points[1] - follower.turn_in_m() * np.array([1.0, 0.0])
    landed = switch + drift * rotating / 0.14 * 2.0
    assert abs(float(path.cross_track(1, landed))) < 1e-3
