"""Gait optimisation: its SPEC's errors, a small problem whose optimum is known, its outputs, and a stop."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import tomllib

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from purcell_twin.optimise.families import family, fourier_rows
from purcell_twin.optimise.search import cycles_for, misses
from purcell_twin.optimise.spec import load_spec
from purcell_twin.optimise.study import optimise
from purcell_twin.runs.commands import evaluate
from purcell_twin.settings import config
from twin.errors import ConfigError

SQUARE_AT_ONE_SECOND = """
preset = "symmetric"
plant = "analytic"
objective = "distance_per_cycle"
family = "square"
max_evaluations = 150
seed = 0
[fixed]
"gait.period_s" = 1.0
"""


def _spec(tmp_path, text: str, name: str = "spec.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_a_speed_cap_is_missed_by_a_faster_gait_only(tmp_path):
    """limits.speed_max_mps: a gait faster than the cap misses it by its excess relative to the cap; one at or below
    it misses nothing; without the entry there is no cap."""
    capped = load_spec(_spec(tmp_path, SQUARE_AT_ONE_SECOND + "\n[limits]\nspeed_max_mps = 0.01\n", "capped.toml"))
    figures = {"net_rotation_per_cycle_rad": 0.0}
    assert misses(capped, {**figures, "speed_mps": 0.015}) == {"speed_cap": pytest.approx(0.5)}
    assert misses(capped, {**figures, "speed_mps": 0.01}) == {}
    free = load_spec(_spec(tmp_path, SQUARE_AT_ONE_SECOND, "free.toml"))
    assert free.speed_max_mps is None and misses(free, {**figures, "speed_mps": 5.0}) == {}


@pytest.mark.parametrize(
    "text, message",
    [
        ('objective = "fast"', "objective: 'fast' is not one of speed, cost_of_transport, distance_per_cycle"),
        ('family = "square"\nharmonics = 2', "harmonics: applies to the fourier family"),
        ("harmonics = 0", "harmonics: 0: a whole number from 1 to 8"),
        ('plant = "analytic"\nobjective = "cost_of_transport"', "objective: cost_of_transport needs the motors"),
        ("max_evaluations = 5", "max_evaluations: 5: at least 40 for 10 coordinates"),
        ("max_evaluations = 0", "max_evaluations: 0: a whole number from 1"),
        ('objective = "distance_per_cycle"\n[free.period_s]\nlow = 1\nhigh = 2', "objective: distance_per_cycle with"),
        (
            'objective = "turn_left"\n[limits]\nnet_rotation_per_cycle_rad = 0.1',
            "limits.net_rotation_per_cycle_rad: a turn objective searches the turn itself",
        ),
        ('objective = "turn_right"\n[free.period_s]\nlow = 1\nhigh = 2', "objective: turn_right is a turn per cycle"),
        ('[fixed.gait]\nkind = "circle"', "fixed.gait.kind: is chosen by the family searched"),
        ('[fixed]\n"gait.direction" = "cw"', "fixed.gait.direction: is chosen by the family"),
        ('[fixed]\n"gait.cycles" = 3', "fixed.gait.cycles: is chosen by min_duration_s"),
        ("[limits]\nspeed_min_mps = 5", "limits.speed_min_mps: 5: at most 1 m/s"),
        ("[limits]\namplitude_max_rad = 1e-9", "limits.amplitude_max_rad: 1e-09 rad: within [0.05, "),
        ("speed = 1", "speed: unknown entry"),
        ('[fixed]\n"hydro.C_X" = 1', "fixed.hydro.C_X: unknown parameter 'hydro.C_X'"),
        ('[fixed]\n"gait.kind" = "circle"', "fixed.gait.kind: is chosen by the family searched"),
        ('[fixed]\n"gait.plant" = "twin"', "fixed.gait.plant: is chosen by the top-level `plant`"),
        ('[fixed]\n"gait.period_s" = -1.0', "fixed.gait.period_s: gait.period_s = -1.0 is out of range"),
        ('[fixed]\n"gait.period_s" = 1.0\n[free.period_s]\nlow = 0.5\nhigh = 2', "free.period_s: the period is fixed"),
        ("[free.period_s]\nlow = 2.0\nhigh = 1.0", "free.period_s: [2, 1] s: needs low < high"),
        ("[free.period_s]\nlow = 0.5", "free.period_s.high: missing"),
        ("[free.amplitude]\nlow = 0.5", "free.amplitude: unknown entry"),
        ("[limits]\nspeed_min_mps = -0.1", "limits.speed_min_mps: -0.1: a speed"),
        ("[limits]\nspeed_max_mps = 0", "limits.speed_max_mps: 0: a speed above limits.speed_min_mps (0)"),
        (
            "[limits]\nspeed_min_mps = 0.02\nspeed_max_mps = 0.01",
            "limits.speed_max_mps: 0.01: a speed above limits.speed_min_mps (0.02) and at most 1 m/s",
        ),
        ("[limits]\nspeed_max_mps = 2", "limits.speed_max_mps: 2: a speed above"),
        ('[limits]\nnet_rotation_per_cycle_rad = "any"\nrotation_tolerance_rad = 0.1', "tolerance_rad: applies to"),
        ('[limits]\nnet_rotation_per_cycle_rad = "some"', "net_rotation_per_cycle_rad: 'some': a number in [-3, 3]"),
        (
            "[limits]\nnet_rotation_per_cycle_rad = 0.1\nrotation_tolerance_rad = 0",
            "tolerance_rad: 0 rad: within [1e-05",
        ),
        ("[limits]\nrotation_tolerance_rad = 5e-324", "tolerance_rad: 4.94066e-324 rad: within [1e-05, 1] rad"),
        ("[limits]\namplitude_max_rad = 3.0", "limits.amplitude_max_rad: 3 rad: within [0.05, 1.5358] rad, the joint"),
        ("[limits]\nturn = 0.1", "limits.turn: unknown entry"),
        ("limits = 3", "limits: expected a table"),
        ("seed = true", "seed: True: a whole number"),
        ('family = "square"\n[[start]]\nkind = "square"', "start: applies to the fourier family, and the family is"),
        ("start = 3", "start: expected tables ([[start]]"),
        ('[[start]]\nkind = "square"\nspeed = 1', "start[1].speed: unknown entry"),
        ('[[start]]\nkind = "square"\n[[start]]\nplant = "twin"', "start[2].plant: unknown entry"),
        ("[[start]]\namplitude_rad = 1.0", "start[1].kind: missing"),
        (
            '[[start]]\nkind = ["square"]',
            "start[1].kind: ['square']: one of square, bisquare, circle, polygon, fourier",
        ),
        (
            '[free.period_s]\nlow = 1\nhigh = 2\n[[start]]\nkind = "square"\nperiod_s = 1.2345',
            "start[1].period_s: 1.2345 s: a whole number of control periods",
        ),
        (  # within the bound at every instant, yet a coefficient beyond the search's box
            'harmonics = 3\n[limits]\namplitude_max_rad = 1.0\n[[start]]\nkind = "fourier"\n'
            "fourier = [[0, 0], [1.15, 0], [0, 1.15], [0, 0], [0, 0], [-0.2, 0], [0, 0.2]]",
            "start[1]: as 3 harmonic(s) its alpha1.cos1 is 1.15 rad, beyond the search's +-1 for every coefficient",
        ),
        (
            '[[start]]\nkind = "square"\ncorners = [[1, 1], [-1, 1], [-1, -1]]',
            "start[1].corners: does not apply to a square gait (its entries: amplitude_rad, direction, kind, period_s)",
        ),
        ('[[start]]\nkind = "blob"', "start[1]: gait.kind"),
        ('[[start]]\nkind = "square"\nperiod_s = 1.0', "start[1].period_s: applies where the period is free"),
        (
            '[free.period_s]\nlow = 1\nhigh = 2\n[[start]]\nkind = "square"\nperiod_s = 3.0',
            "start[1].period_s: 3 s: within the free period's [1, 2]",
        ),
        (
            '[[start]]\nkind = "square"\namplitude_rad = 1.2\n[limits]\namplitude_max_rad = 1.0',
            "start[1]: its loop reaches 1.2 rad, beyond the amplitude bound 1",
        ),
        (
            "harmonics = 1" + '\n[[start]]\nkind = "circle"' * 41,
            "start: 41 gaits: at most 40 (the first generation's 42 less",
        ),
        (
            '[free.period_s]\nlow = 1\nhigh = 2\n[[start]]\nkind = "square"',
            "start[1].period_s: missing (the period is free: a period in [1, 2] s)",
        ),
        (
            '[free.period_s]\nlow = 1\nhigh = 2\n[[start]]\nkind = "square"\nperiod_s = -1',
            "start[1].period_s: -1 s: within the free period's [1, 2] s",
        ),
        (  # a corner between the samples of an even traversal (the longest edges first) still counts
            '[limits]\namplitude_max_rad = 1.0\n[[start]]\nkind = "polygon"\n'
            "corners = [[0.0, 1.0], [-1.0, 0.2], [0.0, -1.0], [1.002, 0.0]]",
            "start[1]: its loop reaches 1.002 rad, beyond the amplitude bound 1",
        ),
        (
            'harmonics = 2\n[[start]]\nkind = "fourier"\nfourier = [[0, 0], [0.5, 0], [0, 0.5], [1, 0], [0, 1]]',
            "start[1]: as 2 harmonic(s) a higher harmonic outweighs the first",
        ),
        (
            'harmonics = 3\n[[start]]\nkind = "bisquare"\namplitude_rad = 1.5\n[[start]]\nkind = "fourier"\n'
            "fourier = [[0, 0], [0.6, 0], [0, 0.6], [0.4, 0], [0, 0.4]]",  # an inner loop: 0.4 > 0.6 / 2
            "start[2]: as 3 harmonic(s) its loop winds 2 times",
        ),
    ],
)
def test_spec_errors_are_one_line_naming_the_entry(tmp_path, text, message):
    path = _spec(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_spec(path)
    assert str(err.value).startswith(f"{path}: ") and message in str(err.value), str(err.value)
    assert "\n" not in str(err.value)


def test_a_spec_that_is_a_folder_or_not_toml_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="is a folder"):
        load_spec(tmp_path)
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_spec(_spec(tmp_path, "plant = "))


def test_every_point_of_a_family_box_is_a_gait_within_the_bound():
    """The repair: random points of each family's box, shrunk where needed, all reach at most the bound, a
    Fourier point's higher harmonics are no larger than its fundamental (one traversal per period), and a
    point inside it all is left alone; their overrides resolve to valid parameters."""
    rng = np.random.default_rng(3)
    for name in ("fourier", "square", "circle"):
        fam = family(name, 1.2, harmonics=2)
        for u in rng.random((20, len(fam.coordinates))):
            x = fam.low + u * (fam.high - fam.low)
            assert fam.peak(fam.repaired(x)) <= 1.2 + 1e-9
            config.load(dotted=fam.overrides(x))
            if name == "fourier":
                norms = np.linalg.norm(fourier_rows(fam.repaired(x))[1:].reshape(-1, 2, 2), axis=(1, 2))
                assert np.all(norms[1:] <= norms[0] * (1 + 1e-12))
    twice = np.zeros((5, 2))
    twice[3:] = [[0.4, 0.0], [0.0, 0.4]]  # only the second harmonic: a circle traversed twice per period
    twice[1] = [0.1, 0.0]
    repaired = fourier_rows(family("fourier", 1.2).repaired(twice.T.reshape(-1)))
    np.testing.assert_allclose(np.linalg.norm(repaired[3:]), 0.1)
    np.testing.assert_array_equal(repaired[:3], twice[:3])
    square = family("square", 1.2)
    np.testing.assert_array_equal(square.repaired([0.5, 0.2]), [0.5, 0.2])
    np.testing.assert_allclose(square.repaired([1.0, 0.5]), [0.8, 0.4])


@pytest.mark.parametrize(
    "kind, rows, direction, winds",
    [
        ("square", (), "ccw", 1),
        ("square", (), "cw", 1),
        ("bisquare", (), "ccw", 1),  # a figure-eight: once around each lobe, in opposite senses
        ("fourier", [[0, 0], [0.5, 0], [0, 0.5], [0, 0], [0, 0]], "ccw", 1),
        ("fourier", [[0, 0], [0, 0], [0, 0], [0.5, 0], [0, 0.5]], "ccw", 2),  # a circle traversed twice
        ("fourier", [[0, 0], [0.5, 0], [0, 0.5], [0.4, 0], [0, 0.4]], "ccw", 2),  # a loop with an inner loop
        ("fourier", [[0, 0], [0.5, 0], [0, 0.5], [0.1, 0], [0, 0.1]], "ccw", 1),  # a dented circle: once
        ("fourier", [[0, 0], [0.5, 0], [0, 0], [0, 0], [0, 0.5]], "ccw", 1),  # sin 2 phi against cos phi: an eight
    ],
)
def test_the_winding_number_counts_how_often_a_loop_goes_around(kind, rows, direction, winds):
    from controllers.gaits import make_gait
    from controllers.shape_space import largest_winding

    gait = make_gait(kind, 0.6, 2.0, direction, fourier=rows)
    assert largest_winding(gait(np.arange(720) * 2.0 / 720)[0]) == winds


def test_a_curl_of_the_other_sense_does_not_hide_an_inner_loop():
    """The analytic search at 2 s found such a loop once the turning number was the criterion: the direction of
    motion turns once over its cycle (the inner loop's turn cancelled by a small curl the other way), but inside
    its inner loop it winds twice."""
    import json
    from pathlib import Path

    from controllers.gaits import make_gait
    from controllers.shape_space import largest_winding

    found = Path(__file__).parent / "data" / "hidden_inner_loop.json"
    rows = json.loads(found.read_text())["gait.fourier"]
    gait = make_gait("fourier", 0.0, 2.0, fourier=rows)
    alpha, alpha_dot, _ = gait(np.arange(720) * 2.0 / 720)
    heading = np.unwrap(np.arctan2(alpha_dot[:, 1], alpha_dot[:, 0]))
    assert round((heading[-1] - heading[0]) / (2 * np.pi)) == 1  # the tangent turns once
    assert largest_winding(alpha) == 2


def test_a_gait_that_turns_more_than_once_is_refused_without_a_run():
    """At a fixed period a loop traversed twice is the same loop at half the period: the evaluation refuses it
    before any run, and the search ranks it outside the limits by its turns beyond one."""
    from purcell_twin.optimise.search import INFEASIBLE, evaluate_gait, penalised

    twice = {"gait.kind": "fourier", "gait.fourier": [[0, 0], [0, 0], [0, 0], [0.5, 0], [0, 0.5]]}
    result = evaluate_gait(config.DEFAULT_PRESET, {**twice, "gait.plant": "analytic"})
    assert result["status"] == "refused" and result["figures"] is None and result["wall_time_s"] < 0.5
    assert "winds 2 times around a part of shape space" in result["error"]
    spec = load_spec(_write(SQUARE_AT_ONE_SECOND))
    assert penalised(spec, result) == INFEASIBLE * 2


def _write(text: str):
    import tempfile
    from pathlib import Path

    path = Path(tempfile.mkdtemp()) / "spec.toml"
    path.write_text(textwrap.dedent(text))
    return path


def _centred_square_distance(amplitude: float) -> float:
    params = config.load(
        "symmetric",
        dotted={"gait.plant": "analytic", "gait.amplitude_rad": amplitude, "gait.period_s": 1.0, "gait.cycles": 10},
    )
    steady = evaluate("gait", params)["steady"]
    return float(np.hypot(steady["dx_per_cycle_m"], steady["dy_per_cycle_m"]))


@pytest.mark.slow  # a search of 150 evaluations, 20 s
def test_the_square_with_the_longest_stride_at_a_fixed_period_is_found(tmp_path):
    """The distance per cycle of the square at T = 1 s on the analytic model of the symmetric swimmer peaks
    inside the range (about 1.1 rad); 150 evaluations of the search find it: its amplitude within 0.03 rad of
    the peak the test finds by itself (a scalar search over centred squares), its distance at least the peak's
    less 0.2 %. The search may offset the square along the diagonal, which turns it: the default limit (a
    straight gait, +- 0.01 rad per cycle) keeps the offset small."""
    peak = minimize_scalar(lambda a: -_centred_square_distance(a), bounds=(0.7, 1.4), method="bounded")
    result = optimise(load_spec(_spec(tmp_path, SQUARE_AT_ONE_SECOND)), workers=1)
    summary = result["summary"]
    assert summary["status"] == "completed" and summary["evaluations"] <= 150
    optimum = summary["optimum"]
    assert abs(optimum["coordinates"]["amplitude_rad"] - peak.x) < 0.03, (optimum["coordinates"], peak.x)
    assert optimum["value"] >= -peak.fun * 0.998
    assert summary["baseline"]["amplitude_rad"] == optimum["coordinates"]["amplitude_rad"]  # its own baseline
    assert len(result["history"]) == summary["evaluations"]


@pytest.mark.parametrize("objective, sense", [("turn_left", 1.0), ("turn_right", -1.0)])
def test_a_turn_objective_finds_a_gait_turning_its_way(tmp_path, objective, sense):
    """Searching the square family on the analytic model for the largest turn per cycle in one sense, with no
    turn limit: the optimum turns that way, more than the straight square does (the symmetric swimmer's: 0), and
    its reported value is the turn it measured."""
    text = SQUARE_AT_ONE_SECOND.replace('"distance_per_cycle"', f'"{objective}"').replace("150", "40")
    summary = optimise(load_spec(_spec(tmp_path, text)), workers=1)["summary"]
    assert summary["status"] == "completed"
    optimum = summary["optimum"]
    assert sense * optimum["value"] > 0.01, optimum
    assert optimum["value"] == optimum["figures"]["net_rotation_per_cycle_rad"]


def _fastest_found(tmp_path, starts: str) -> float:
    """The speed (m/s) the smallest fourier search (one harmonic, 24 evaluations, no baseline) finds on the
    analytic model at T = 1 s, with the SPEC's [[start]] entries ``starts``."""
    text = """
    preset = "symmetric"
    plant = "analytic"
    objective = "speed"
    family = "fourier"
    harmonics = 1
    max_evaluations = 24
    min_duration_s = 4.0
    [fixed]
    "gait.period_s" = 1.0
    """
    summary = optimise(load_spec(_spec(tmp_path, textwrap.dedent(text) + starts)), workers=1, baseline=False)["summary"]
    assert summary["status"] == "completed" and len(summary["starts"]) == starts.count("[[start]]")
    assert all(s["evaluated"] and s["status"] == "completed" for s in summary["starts"]), summary["starts"]
    return summary["optimum"]["value"]


def test_a_search_starts_from_the_gaits_its_spec_gives(tmp_path):
    """A start gait joins the first generation as it is: the smallest search, given the ellipse that goes
    fastest at this period (found here by a scalar search over round loops of the bound), ends at least as fast
    as that loop, where the same search without it (the same seed, a Latin hypercube alone) ends slower. The
    circle's semi-axis is a start with corners in no sense, so its one-harmonic series is the loop itself."""
    bound = load_spec(_spec(tmp_path, SQUARE_AT_ONE_SECOND)).bound_rad

    def circle_speed(semi_axis: float) -> float:
        dotted = {"gait.plant": "analytic", "gait.kind": "circle", "gait.amplitude_rad": semi_axis}
        dotted |= {"gait.period_s": 1.0, "gait.cycles": cycles_for(1.0, 4.0, config.load("symmetric").gait.cycles)}
        return evaluate("gait", config.load("symmetric", dotted=dotted))["steady"]["speed_mps"]

    best = minimize_scalar(lambda a: -circle_speed(a), bounds=(0.3, bound), method="bounded", options={"xatol": 1e-3})
    start = f'\n[[start]]\nkind = "circle"\namplitude_rad = {float(best.x)!r}\n'
    without, given = _fastest_found(tmp_path, ""), _fastest_found(tmp_path, start)
    assert given >= -best.fun * (1 - 1e-9), (given, -best.fun)
    assert without < -best.fun * 0.99, (without, -best.fun)


def _cli(*args, **kwargs):
    return subprocess.run(
        [sys.executable, "-m", "purcell_twin.cli", *args], capture_output=True, text=True, timeout=300, **kwargs
    )


def test_optimise_writes_its_outputs_and_the_optimum_runs_with_params(tmp_path):
    """The command end to end on a small fourier search: every output, strict JSON with the figures the twin
    measures for the optimum and the best square, and optimum.toml taken by ``gait --params``, which swims as
    the summary says."""
    spec = _spec(
        tmp_path,
        """
        plant = "analytic"
        objective = "speed"
        family = "fourier"
        harmonics = 1
        max_evaluations = 40
        min_duration_s = 4.0
        [fixed]
        "gait.period_s" = 1.0
        """,
    )
    out = tmp_path / "out"
    done = _cli("optimise", str(spec), "--out", str(out), "--workers", "2")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("optimisation completed: speed")
    for name in ("optimum.toml", "optimisation.json", "history.csv", "report.md", "spec.toml", "manifest.json"):
        assert (out / name).is_file(), name
    for name in ("loops", "trajectories", "history"):
        assert (out / "figures" / f"{name}.png").is_file()
    summary = json.loads((out / "optimisation.json").read_text(), parse_constant=pytest.fail)
    for key in ("status", "objective", "value", "evaluations", "twin", "baseline"):
        assert key in summary
    for key in ("speed_mps", "cost_of_transport", "distance_per_cycle_m", "net_rotation_per_cycle_rad"):
        assert summary["twin"][key] is not None and summary["baseline"][key] is not None
    assert {"amplitude_rad", "period_s"} <= set(summary["baseline"])
    assert summary["evaluations"] <= 40
    table = tomllib.loads((out / "optimum.toml").read_text())
    assert table["gait"]["kind"] == "fourier" and table["gait"]["plant"] == "twin"
    again = _cli("gait", "--params", str(out / "optimum.toml"), "--json", "-")
    assert again.returncode == 0, again.stderr
    steady = json.loads(again.stdout)["steady"]
    assert steady["speed_mps"] == summary["twin"]["speed_mps"]  # the same run: the same cycles, the same bits
    assert "x the best square's" in (out / "report.md").read_text()


def _children(pid: int) -> list[str]:
    return subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()


def _pool_started(pid: int) -> bool:
    """Both workers of the pool are there, and still there half a second later (not a passing child, such as
    the probe of MuJoCo's C library)."""
    first = set(_children(pid))
    time.sleep(0.5)
    return len(first & set(_children(pid))) >= 2


@pytest.mark.parametrize(
    "family, sig, code",
    [
        pytest.param("square", signal.SIGINT, 130, marks=pytest.mark.slow),  # as SIGTERM's but for the exit code
        ("square", signal.SIGTERM, 143),
        ("fourier", signal.SIGTERM, 143),
    ],
)
def test_a_stopped_optimisation_reports_its_best_point(tmp_path, family, sig, code):
    """Ctrl-C or SIGTERM mid-search: the exit code says which, and the outputs hold the best point reached
    (its figures as evaluated, and its optimum.toml), with no worker left behind. A fourier search stopped
    while its baseline (the square's search, 120 runs first) is still running has no optimum yet: its report
    gives the best square so far and says so, writes no optimum.toml, and reports its start gait unevaluated."""
    text = SQUARE_AT_ONE_SECOND.replace("max_evaluations = 150", "max_evaluations = 100000")
    text = text.replace('family = "square"', f'family = "{family}"')
    spec = _spec(tmp_path, text + ('[[start]]\nkind = "circle"\n' if family == "fourier" else ""))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "purcell_twin.cli", "optimise", str(spec), "--out", str(out), "--workers", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    history = out / "history.csv"
    deadline = time.monotonic() + 120
    while not _pool_started(proc.pid) and time.monotonic() < deadline:  # imports, the SPEC, then the pool
        time.sleep(0.2)
    if not _pool_started(proc.pid):
        proc.kill()
        pytest.fail(f"the pool never started: {proc.communicate()}")
    time.sleep(3.0)  # some hundreds of 20 ms evaluations, even on a loaded machine
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=max(10.0, deadline - time.monotonic()))
    assert proc.returncode == code, err
    summary = json.loads((out / "optimisation.json").read_text())
    assert summary["status"] == ("interrupted" if sig == signal.SIGINT else "terminated")
    rows = history.read_text().splitlines()[1:]
    assert "**Stopped**" in (out / "report.md").read_text()
    if family == "square":
        assert summary["optimum"]["value"] > 0 and summary["evaluations"] == len(rows) > 0
        assert (out / "optimum.toml").is_file()
    else:
        assert summary["optimum"] is None and not (out / "optimum.toml").exists()
        assert summary["baseline"]["value"] > 0 and summary["baseline"]["evaluations"] == len(rows) > 0
        assert "the optimum was not found yet" in (out / "report.md").read_text()
        assert summary["starts"] == [  # its start gait waits for the family's first generation
            {
                "start": 1,
                "kind": "circle",
                "period_s": 1.0,
                "evaluated": False,
                "status": None,
                "feasible": None,
                "figures": None,
            }
        ]
        assert "| 1 | circle | 1 | not evaluated (stopped) |" in (out / "report.md").read_text()
    leftover = subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True)
    assert leftover.stdout.strip() == "", "workers left behind"


@pytest.mark.slow
def test_the_shipped_steering_family_turns_and_swims_as_it_says():
    """Every gait of examples/steering/family.toml, re-run on the twin: its speed within 1 % and its turn per
    cycle within 0.005 rad of what the file says (the same run: only the host's floating point may differ), the
    turns in the order asked and each within its tolerance of the turn asked. Then the gait-design targets on
    what was re-measured: the family spans +-0.3 rad per cycle, keeps 95 % of the straight gait's speed at
    +-0.1, and is at every turn at least as fast as the offset square that family.json records for it."""
    from pathlib import Path

    from purcell_twin.optimise.search import evaluate_gait

    folder = Path(__file__).parents[1] / "examples" / "steering"
    shipped = tomllib.loads((folder / "family.toml").read_text())
    squares = {
        g["turn_per_cycle_rad"]: g["offset_square"] for g in json.loads((folder / "family.json").read_text())["gaits"]
    }
    measured = {}
    for gait in shipped["gait"]:
        dotted = {"gait.plant": "twin", "gait.kind": "fourier", "gait.fourier": gait["fourier"]}
        dotted |= {"gait.period_s": gait["period_s"], "gait.cycles": gait["cycles"]}
        figures = evaluate_gait(config.DEFAULT_PRESET, dotted)["figures"]
        assert figures["speed_mps"] == pytest.approx(gait["speed_mps"], rel=0.01)
        assert figures["net_rotation_per_cycle_rad"] == pytest.approx(gait["net_rotation_per_cycle_rad"], abs=0.005)
        assert abs(figures["net_rotation_per_cycle_rad"] - gait["turn_per_cycle_rad"]) <= 0.01 + 0.005
        measured[gait["turn_per_cycle_rad"]] = figures
    turns = [f["net_rotation_per_cycle_rad"] for f in measured.values()]
    assert turns == sorted(turns)
    assert min(turns) <= -0.3 + 0.01 and max(turns) >= 0.3 - 0.01, turns
    straight = measured[0.0]["speed_mps"]
    assert all(measured[t]["speed_mps"] >= 0.95 * straight for t in (-0.1, 0.1)), measured
    for turn, figures in measured.items():
        square = squares[turn]
        if square["feasible"] and square["speed_mps"] is not None:
            assert figures["speed_mps"] >= square["speed_mps"], (turn, figures, square)
