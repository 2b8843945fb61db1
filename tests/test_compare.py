"""The twin against the analytic model, and the reproduction report."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from purcell_twin import cli
from purcell_twin.paper.reproduce import PAPER, verdict
from purcell_twin.runs.compare import compare
from purcell_twin.settings import config

pytestmark = pytest.mark.slow  # every test here runs the twin for seconds


@pytest.mark.parametrize("form", ["kirchhoff", "inertial", "kelasidi"])
def test_replay_matches_the_analytic_model(form):
    """Twin `morison` and the analytic model share the fluid code and coefficients; fed the twin's true
    joint angles (replay), the analytic model must swim the same: what remains is MuJoCo's implicitfast
    2.5 ms step against LSODA and the spline through the 200 Hz joint samples. Measured: 0.027 % (inertial,
    kelasidi) and 0.17 % (kirchhoff) of the displacement per cycle, 0.05 and 0.22 mm RMS apart over 5
    cycles; the bounds are about twice the larger (a change of step, integrator or spline moves them past it)."""
    params = config.load(dotted={"gait.cycles": 5, "hydro.added_mass_form": form})
    summary, twin, analytic = compare(params, "replay")
    assert summary["rel_diff_displacement"] <= 0.0035
    assert summary["rms_distance_m"] <= 0.0005
    assert len(summary["twin"]["per_cycle"]) == len(summary["analytic"]["per_cycle"]) == 5


def test_reference_mode_shows_what_the_motors_change():
    """From the gait reference, the twin's PD lag (0.1 rad RMS) shows: the trajectories part more than in
    replay, and the twin's joints are tracked with a nonzero error."""
    params = config.load(dotted={"gait.cycles": 3})
    replay, _, _ = compare(params, "replay")
    reference, _, _ = compare(params, "reference")
    assert reference["rms_distance_m"] > 3 * replay["rms_distance_m"]
    assert min(reference["twin"]["joint_tracking"]["rms_error_rad"]) > 0.05


def test_native_models_differ_and_the_cli_writes_the_comparison(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert (
        cli.main(
            [
                "compare",
                "--hydro",
                "native_complete",
                "--cycles",
                "3",
                "--json",
                "-",
                "--out",
                str(out),
                "--rrd",
                str(tmp_path / "cmp.rrd"),
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert {"twin", "analytic", "rms_distance_m", "max_distance_m", "rel_diff_displacement"} <= set(summary)
    assert summary["rel_diff_displacement"] > 0.05  # MuJoCo's own drag and lift are not Morison's
    assert (out / "comparison.png").stat().st_size > 10_000
    from rerun.chunk import RrdReader

    entities = {str(c.entity_path) for c in RrdReader(str(tmp_path / "cmp.rrd")).stream()}
    assert {"/world/trajectory", "/world/analytic/trajectory"} <= entities


def expected_verdict(ours: float, lo: float, hi: float | None = None) -> str:
    """The README's rule, written out here: within 25 % of the paper's value (or of its range) "matches",
    within a factor of 3 "same order of magnitude", else "does not match"."""
    hi = lo if hi is None else hi
    if 0.75 * lo <= ours <= 1.25 * hi:
        return "matches"
    return "same order of magnitude" if lo / 3 <= ours <= 3 * hi else "does not match"


def steady_dx_per_cycle(params) -> float:
    """The displacement per cycle of ``params``' gait on the analytic model, computed here: the gait run
    cycle by cycle on the analytic plant (not the gait command's one continuous run), each cycle's
    displacement taken in the central link's frame at its start, averaged over the second half of the cycles
    (the last alone for two)."""
    from controllers.gaits import gait_from_params
    from twin.plant import AnalyticPlant

    gait, plant = gait_from_params(params), AnalyticPlant(params)
    plant.reset(shape=gait.start)
    starts = [plant.pose()]
    for _ in range(params.gait.cycles):
        plant.set_reference(gait)
        plant.advance(gait.period_s)
        starts.append(plant.pose())
    dx = [math.cos(a[2]) * (b[0] - a[0]) + math.sin(a[2]) * (b[1] - a[1]) for a, b in zip(starts, starts[1:])]
    return float(np.mean(dx[len(dx) // 2 :]))


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    """One reduced study with two presets side by side, for the report's tests (xdist group ``reproduce``)."""
    out = tmp_path_factory.mktemp("reproduce") / "report"
    assert cli.main(["reproduce", "--quick", "--presets", "prototype,kelasidi", "--out", str(out)]) == 0
    return out


@pytest.mark.xdist_group("reproduce")
def test_reproduce_writes_every_table_and_figure(quick_report):
    """Every table, figure and recording; the figure-8 table's displacement per gait is the analytic
    model's on the clockwise square (2 cycles, --quick), recomputed here (measured 0.0437 m, 1e-7 apart), and
    the report's verdicts on it and on the twin's are the README's rule applied to the table's numbers:
    0.0437 m is less than a third of the paper's 0.19 m ("does not match"), the twin's 0.0434 m within 25 % of
    the experiments' 0.036 m ("matches")."""
    out = quick_report
    report = (out / "report.md").read_text()
    for table in ("table_fig8_gait", "table4_flow", "table5_primitives", "table6_follow", "table_steer"):
        assert (out / f"{table}.csv").read_text().count("\n") >= 3
    with open(out / "table_steer.csv") as fh:
        steer = list(csv.DictReader(fh))
    assert len(steer) == 1 * 2 * 2 and {row["correction"] for row in steer} == {"rotate", "steer"}  # --quick
    reached = sum(row["reached end"] == "yes" for row in steer if row["correction"] == "steer")
    assert "## Steering while swimming" in report and f"Steering reaches the end in {reached} of 2 runs" in report
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert figures == sorted(
        [
            "fig8a_xy_time.png",
            "fig8b_trajectory.png",
            "fig9_flow.png",
            "fig12_primitives.png",
            *(f"fig{n}_{p}.png" for n in (13, 15) for p in ("straight", "inclined", "combined")),
        ]
    )
    for name in figures:
        assert f"figures/{name}" in report and (out / "figures" / name).stat().st_size > 10_000
    assert len(list((out / "recordings").glob("*.rrd"))) == 9
    with open(out / "table_fig8_gait.csv") as fh:
        rows = {row["metric"]: row for row in csv.DictReader(fh)}
    ours, twin = float(rows["dx_per_gait_m"]["analytic"]), float(rows["dx_per_gait_m"]["twin"])
    square = config.load(dotted={"gait.kind": "square", "gait.direction": "cw", "gait.cycles": 2})
    assert ours == pytest.approx(steady_dx_per_cycle(square), abs=1e-6)
    assert f"{ours:.3f} m (kelasidi" in report
    assert f"in simulation: {expected_verdict(ours, 0.19)} " in report
    assert f"against its experiments' 0.036 m: {expected_verdict(twin, 0.036)} (twin)" in report
    assert "calibrated" in report  # the follower's amplitude was chosen to give the rotation: no match claimed


@pytest.mark.xdist_group("reproduce")
def test_reproduce_puts_presets_side_by_side(quick_report):
    """--presets: a column per preset, each value its own run's: the simulated displacement per gait is the
    preset's own gait (kelasidi: 10 cycles of the ccw square) on the analytic model, recomputed here
    (measured 0.129 m, as printed to 3 figures), with the README's verdict on it (within a factor of 3 of
    0.19 m, not within 25 %: "same order of magnitude"); each preset's count of matches is its column's."""
    out = quick_report
    with open(out / "table_presets.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["the paper's", "value", "prototype", "kelasidi"] and len(rows) == 9
    report = (out / "report.md").read_text()
    assert "## The presets side by side" in report
    first = next(r for r in rows if r[0] == PAPER["sim_dx_per_gait_m"].where)
    for column, preset in ((2, "prototype"), (3, "kelasidi")):
        printed, said = first[column].split(" (")
        ours = abs(steady_dx_per_cycle(config.load(preset)))
        assert float(printed) == pytest.approx(ours, abs=0.5 * 10 ** (math.floor(math.log10(ours)) - 2))
        assert said == f"{expected_verdict(ours, 0.19)})"
        matches = sum(row[column].endswith("(matches)") for row in rows[1:])
        assert f"- `{preset}` matches {matches} of the 8 numbers." in report


@pytest.mark.parametrize(
    "ours, paper, expected",
    [
        (0.19, 0.19, "matches"),
        (0.19 * 1.25, 0.19, "matches"),
        (0.19 * 1.26, 0.19, "same order of magnitude"),
        (0.19 / 3, 0.19, "same order of magnitude"),
        (0.19 / 3.1, 0.19, "does not match"),
        (5.5, (5.0, 6.0), "matches"),
        (7.6, (5.0, 6.0), "same order of magnitude"),
    ],
)
def test_a_verdict_matches_only_inside_its_stated_tolerance(ours, paper, expected):
    assert verdict(ours, paper) == expected


def test_mujoco_swimmers_get_their_thrust_from_the_kutta_lift(prototype):
    """The claim in the README: in MuJoCo's ellipsoid model the blunt drag acts along each link's velocity,
    so without the Kutta lift term (geom_fluid[4]) a native_complete swimmer hardly swims."""
    from controllers.gaits import gait_from_params
    from twin.trajectory import per_cycle
    from twin.twin_plant import TwinPlant

    params = config.apply(prototype, dotted={"hydro.model": "native_complete"})
    gait = gait_from_params(params)
    steady = []
    for kutta in (True, False):
        plant = TwinPlant(params)
        if not kutta:
            plant.model.geom_fluid[plant.model.geom_fluid[:, 0] > 0, 4] = 0.0
        steady.append(abs(per_cycle(plant.run_gait(gait, 3))[-1]["dx_m"]))
    assert steady[1] < 0.2 * steady[0]
