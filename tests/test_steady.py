"""A gait is steady when its last cycles agree: the rule on made-up cycles, the summary and the result line
of a run that is and of one that is not, and calibrate penalising a steady metric of a run that never is."""

from __future__ import annotations

import json

from calibration_targets import ONE_PARAMETER

from purcell_twin import cli
from purcell_twin.calibration.fit import calibrate
from purcell_twin.calibration.spec import load_targets
from purcell_twin.runs.commands import run
from purcell_twin.settings import config
from twin.trajectory import STEADY_CYCLES, STEADY_TOLERANCE, unsteadiness


def rows(distances, turns=None):
    turns = turns or [0.0] * len(distances)
    return [{"dx_m": d, "dy_m": 0.0, "dtheta_rad": t, "y_peak_to_peak_m": 0.0} for d, t in zip(distances, turns)]


def test_the_last_cycles_must_agree_within_the_tolerance_in_distance_and_turn():
    """Distances of the last three within 5 % of their mean: steady; just beyond: not, with the numbers; the
    first cycles (the start from rest) do not count; turns are judged alike; the floors keep a cycle that
    hardly moves or turns from being judged by its noise; fewer than three cycles cannot be judged."""
    assert unsteadiness(rows([0.01, 0.05, 0.100, 0.102, 0.104])) is None  # spread 3.9 %
    reason = unsteadiness(rows([0.01, 0.05, 0.100, 0.103, 0.106]))  # spread 5.8 %
    assert reason is not None and "distances (0.1, 0.103, 0.106 m) spread 5.8%" in reason and "5%" in reason
    assert STEADY_CYCLES == 3 and STEADY_TOLERANCE == 0.05
    assert unsteadiness(rows([0.1] * 3, [0.20, 0.21, 0.22])) is not None  # 9.5 % of 0.21 rad
    assert unsteadiness(rows([0.1] * 3, [0.20, 0.205, 0.209])) is None
    assert unsteadiness(rows([0.1] * 3, [0.010, 0.011, 0.012])) is None  # 2 mrad: within 5 % of the 0.05 rad floor
    assert unsteadiness(rows([0.1] * 3, [0.010, 0.012, 0.014])) is not None  # 4 mrad: beyond it
    assert unsteadiness(rows([1.0e-4, 1.2e-4, 1.4e-4])) is None  # 40 um: within 5 % of the 1 mm floor
    assert "2 whole cycle(s)" in unsteadiness(rows([0.1, 0.1]))


def test_a_run_still_accelerating_has_no_steady_block_and_says_why(tmp_path, capsys):
    """The default gait from rest takes five cycles on the analytic plant to settle: at four the summary's
    steady block is null with the reason, which the result line prints; at six it is there."""
    dotted = {"gait.plant": "analytic", "gait.period_s": 2.0}
    early, _ = run("gait", config.load(dotted={**dotted, "gait.cycles": 4}))
    assert early["steady"] is None and "not steady: the last 3 cycles' distances" in early["steady_reason"]
    later, _ = run("gait", config.load(dotted={**dotted, "gait.cycles": 6}))
    assert later["steady"] is not None and later["steady_reason"] is None
    assert (
        cli.main(["gait", "--plant", "analytic", "--period", "2", "--cycles", "4", "--json", str(tmp_path / "g.json")])
        == 0
    )
    assert "not steady: the last 3 cycles' distances" in capsys.readouterr().out
    assert json.loads((tmp_path / "g.json").read_text())["steady"] is None


# the tests' one-parameter fit, measured on the steady cycles of three cycles from rest
STEADY_FIT = ONE_PARAMETER.replace('"gait.cycles" = 2', '"gait.cycles" = 3').replace(
    'metrics."total.dx_m" = { value = 0.076', 'metrics."steady.dx_per_cycle_m" = { value = 0.05'
)
assert STEADY_FIT.count("steady.dx_per_cycle_m") == 1 and '"gait.cycles" = 3' in STEADY_FIT


def test_a_steady_metric_of_a_run_that_never_settles_is_penalised_and_reported(tmp_path):
    """Three cycles from rest are never steady (the first is the start): every evaluation is a failure of
    status 'unsteady' with the reason, the targets are not evaluated, and the report's verdict says so."""
    path = tmp_path / "targets.toml"
    path.write_text(STEADY_FIT)
    summary = calibrate(load_targets(path), workers=1)
    failed = summary["failed_evaluations"]
    assert failed and {f["status"] for f in failed} == {"unsteady"}
    assert all("not steady" in f["error"] for f in failed)
    assert summary["experiments"][0]["status_after"] == "unsteady"
    assert summary["experiments"][0]["targets"][0]["after"] is None
