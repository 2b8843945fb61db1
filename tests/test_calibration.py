"""purcell-twin calibrate: known parameters recovered within their uncertainty, identifiability, bad TARGETS,
failed evaluations survived, Ctrl-C, the fitted file, and the shipped presets against their targets."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from calibration_targets import ONE_PARAMETER

from purcell_twin import cli
from purcell_twin.calibration import fit as calibration
from purcell_twin.calibration.report import markdown
from purcell_twin.calibration.residuals import evaluate, residuals
from purcell_twin.calibration.spec import METRICS, PLANT_PATHS, load_targets
from purcell_twin.runs import commands
from purcell_twin.runs.commands import metrics
from purcell_twin.runs.follow_run import run_follow
from purcell_twin.runs.gait_runs import run_gait
from purcell_twin.settings import config
from twin.errors import ConfigError, SimulationDiverged
from twin.sensors import joint_zeros

ROOT = Path(__file__).parents[1]
TRUE = {"hydro.C_D": 1.5, "hydro.C_A": 0.8}
GAIT = {"gait.cycles": 3, "gait.period_s": 2.0, "gait.amplitude_rad": 1.0}


def write_series(
    folder: Path, noise_m: float, seed: int = 1, preset: str = "symmetric", encoders=False, gait: dict = GAIT
) -> Path:
    """A motion-capture CSV of the analytic model at TRUE, at 10 Hz, in a frame of its own (shifted and
    turned), with Gaussian noise of noise_m on the positions and 5 noise_m (rad) on the heading; with
    ``encoders`` at 100 Hz, with the joint angles as the encoders read them (true angle less the zero)."""
    params = config.load(preset, dotted={**gait, **TRUE})
    _, traj = run_gait(params)
    every = slice(None, None, 1 if encoders else 10)  # the encoders at 100 Hz: a spline through them keeps the gait
    t, pose = traj.t[every], traj.pose[every].copy()
    turn = 0.3
    c, s = math.cos(turn), math.sin(turn)
    pose[:, :2] = pose[:, :2] @ np.array([[c, s], [-s, c]]) + [1.0, -2.0]
    pose[:, 2] += turn
    pose += np.random.default_rng(seed).normal(size=pose.shape) * [noise_m, noise_m, 5 * noise_m]
    columns = [t + 3.0, *pose.T]
    if encoders:
        columns += list((traj.alpha[every] - joint_zeros(params)).T)
    path = folder / f"mocap_{noise_m:g}{'_encoders' if encoders else ''}.csv"
    header = "t,x,y,theta" + (",alpha1,alpha2" if encoders else "")
    rows = "\n".join(",".join(f"{v:.9f}" for v in row) for row in zip(*columns))
    path.write_text(header + "\n" + rows + "\n")
    return path


def targets(folder: Path, body: str, name: str = "targets.toml") -> Path:
    path = folder / name
    path.write_text(body)
    return path


SERIES_FIT = """preset = "symmetric"
plant = "analytic"
[base]
"gait.cycles" = 3
"gait.period_s" = 2.0
"gait.amplitude_rad" = 1.0
[free."hydro.C_D"]
low = 0.5
high = 3.0
start = 2.5
[free."hydro.C_A"]
low = 0.3
high = 1.5
start = 1.2
[experiments.mocap]
command = "gait"
series = {{ file = "{file}", sigma_m = {sigma}, sigma_rad = {sigma_rad} }}
"""


def fit_series(tmp_path: Path, noise_m: float, stated: float = 1.0) -> dict:
    """The fit of a series with noise noise_m, its uncertainty stated as ``stated`` x the true one."""
    csv = write_series(tmp_path, noise_m)
    body = SERIES_FIT.format(file=csv.name, sigma=stated * noise_m, sigma_rad=stated * 5 * noise_m)
    return calibration.calibrate(load_targets(targets(tmp_path, body, f"t_{noise_m:g}_{stated:g}.toml")), workers=1)


@pytest.mark.slow  # a fit of seconds
def test_known_parameters_are_recovered_within_their_uncertainty(tmp_path):
    """A noisy pose series of the model at known C_D, C_A, in a frame of its own, fitted from elsewhere:
    within 3 sd of the truth (measured 1.1 and 1.5 sd); with half the noise the sd halves (measured 0.51,
    0.50: the residual is linear in the noise near the fit) and chi-square per dof is near 1 (measured
    0.76; its spread over 180 residuals is about 0.1, and the frame's fit takes 3 of them)."""
    by_noise = {n: fit_series(tmp_path, n) for n in (0.002, 0.001)}
    for summary in by_noise.values():
        assert summary["status"] == "completed"
        assert summary["identifiability"]["unidentified"] == []
        assert 0.6 < summary["chi2_per_dof"] < 1.4
        for f in summary["free"]:
            assert abs(f["fitted"] - TRUE[f["path"]]) < 3 * f["sd"], f
    for coarse, fine in zip(by_noise[0.002]["free"], by_noise[0.001]["free"]):
        assert fine["sd"] / coarse["sd"] == pytest.approx(0.5, abs=0.1)


@pytest.mark.slow  # a fit of seconds
def test_encoder_angles_drive_the_joints(tmp_path):
    """The prototype (its rear joint 0.035 rad off its encoder zero) recorded with its encoders on one gait,
    fitted with TARGETS that name another gait (amplitude 0.5 rad instead of 1.0): the joints follow the
    recorded angles, so the fit still recovers C_D and C_A within 3 sd (measured 0.1 and 1.4 sd; chi-square
    per dof 1.02). The recorded gait has smooth edges:
    a spline through the samples of the paper's piecewise-linear gait rounds its corners, which biases
    C_D by 1.4 % (4.7 sd here)."""
    csv = write_series(tmp_path, 0.002, preset="prototype", encoders=True, gait={**GAIT, "gait.profile": "smooth"})
    body = SERIES_FIT.format(file=csv.name, sigma=0.002, sigma_rad=0.01)
    body = body.replace('preset = "symmetric"', 'preset = "prototype"').replace(
        'amplitude_rad" = 1.0', 'amplitude_rad" = 0.5'
    )
    summary = calibration.calibrate(load_targets(targets(tmp_path, body)), workers=1)
    for f in summary["free"]:
        assert abs(f["fitted"] - TRUE[f["path"]]) < 3 * f["sd"], f
    twin = body.replace('plant = "analytic"', 'plant = "twin"')
    with pytest.raises(ConfigError, match="encoder angles drive the analytic model's joints"):
        load_targets(targets(tmp_path, twin, "twin.toml"))


@pytest.mark.slow  # a fit of seconds
def test_uncertainties_do_not_depend_on_an_overstated_sigma(tmp_path):
    """Every sigma stated 10x too large: the same fit, and the same sd, since the covariance is scaled by the
    residual (chi-square per dof 1/100 here); only the cost drops a hundredfold. The optimiser's path differs,
    so it stops elsewhere within its tolerance. Measured: values within 1.5e-4 sd, sd within 7e-6."""
    right, overstated = fit_series(tmp_path, 0.002), fit_series(tmp_path, 0.002, stated=10.0)
    assert overstated["chi2_per_dof"] == pytest.approx(right["chi2_per_dof"] / 100, rel=0.01)
    for a, b in zip(right["free"], overstated["free"]):
        assert abs(b["fitted"] - a["fitted"]) < 5e-4 * a["sd"]
        assert b["sd"] == pytest.approx(a["sd"], rel=3e-5)


PRODUCT_PAIR = """preset = "prototype"
plant = "analytic"
[base]
"hydro.float_added_mass" = "none"
"gait.cycles" = 5
"gait.period_s" = 2.0
"gait.amplitude_rad" = 1.2
[free."float.C_D"]
low = 0.5
high = 2.0
start = 1.2
[free."float.draft_m"]
low = 0.01
high = 0.04
start = 0.03
[free."hydro.C_A"]
low = 0.5
high = 1.5
start = 1.0
[experiments.square]
command = "gait"
metrics."steady.dx_per_cycle_m" = { value = 0.06, sigma = 0.002, abs = true }
metrics."steady.y_peak_to_peak_m" = { value = 0.08, sigma = 0.002 }
metrics."steady.dtheta_per_cycle_rad" = { value = 0.01, sigma = 0.002, abs = true }
metrics."total.dy_m" = { value = 0.01, sigma = 0.002, abs = true }
"""


@pytest.mark.slow  # a fit of seconds
def test_a_pair_that_enters_only_as_a_product_is_reported_unidentified(tmp_path):
    """Without its added mass the float enters the analytic model only through its drag, rho C_D draft x
    its length or width: C_D and draft are one parameter to the targets. The report names both, gives them
    no uncertainty (null, and why) and says so; C_A, which acts otherwise, is left identified."""
    summary = calibration.calibrate(load_targets(targets(tmp_path, PRODUCT_PAIR)), workers=1)
    ident = summary["identifiability"]
    assert ident["unidentified"] == ["float.C_D", "float.draft_m"]
    assert [w["parameters"] for w in ident["weak_combinations"]] == [["float.C_D", "float.draft_m"]]
    sd = {f["path"]: (f["sd"], f["sd_reason"]) for f in summary["free"]}
    assert sd["float.C_D"] == (None, "unidentified: it enters the targets only in a combination with float.draft_m")
    assert sd["float.draft_m"] == (None, "unidentified: it enters the targets only in a combination with float.C_D")
    assert math.isfinite(sd["hydro.C_A"][0]) and sd["hydro.C_A"][1] is None
    text = markdown(load_targets(tmp_path / "targets.toml"), summary)
    assert "`float.C_D`, `float.draft_m` enter the targets only in a combination" in text


GOOD = ONE_PARAMETER

BAD_TARGETS = [  # (what replaces what in GOOD, or the whole text; what the one line names)
    (('"hydro.C_D"]', '"hydro.C_X"]'), "free.hydro.C_X: unknown parameter 'hydro.C_X'"),
    (("total.dx_m", "steady.speed"), "experiments.square.metrics.steady.speed: a gait run does not"),
    (("total.dx_m", "steady.dx_per_cycle_m"), "steady.dx_per_cycle_m: a steady metric needs a run of at least 3"),
    (("low = 1.0", "low = -1.0"), "free.hydro.C_D.low: -1 is outside the parameter's range [0, 5]"),
    (("high = 3.0", "high = 9.0"), "free.hydro.C_D.high: 9 is outside the parameter's range [0, 5]"),
    (("start = 2.0", "start = 4.0"), "free.hydro.C_D.start: 4 is outside [low, high] = [1, 3]"),
    ((", sigma = 0.005", ""), "experiments.square.metrics.total.dx_m.sigma: missing"),
    (("sigma = 0.005", "sigma = 0"), "metrics.total.dx_m.sigma: 0: must be > 0"),
    (("[base]", "[base\n"), "not valid TOML"),
    (('command = "gait"', 'command = "dance"'), "experiments.square.command: 'dance' is not one of gait, follow"),
    (('"gait.cycles" = 2', '"gait.cycles" = -2'), "gait.cycles"),
    (('"gait.cycles" = 2', '"gait.plant" = "twin"'), "base.gait.plant: the plant is the top-level `plant`"),
    (('plant = "analytic"', 'plant = "tank"'), "plant: 'tank' is not one of analytic, twin"),
    (('plant = "analytic"', 'plant = "analytic"\nspeed = 3'), "speed: unknown entry"),
    (("[experiments.square]", "[experiments.square]\nheld_out = true"), "every experiment is held out"),
    (
        ("[experiments.square]", '[experiments.square]\nseries = { file = "no.csv", sigma_m = 0.01, sigma_rad = 0.1 }'),
        "no.csv",
    ),
]


@pytest.mark.parametrize("change, message", BAD_TARGETS, ids=[m for _, m in BAD_TARGETS])
def test_bad_targets_are_one_line_naming_the_file_and_the_entry(tmp_path, capsys, change, message):
    path = targets(tmp_path, GOOD.replace(*change))
    assert cli.main(["calibrate", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and str(path) in err, err
    assert not (tmp_path / "out").exists()  # refused before anything is written


@pytest.mark.parametrize(
    "csv, message",
    [
        ("x,y\n1,2\n", "the first line must be the header t,x,y,theta"),
        ("t,x,y,theta\n0,0,0,0\n1,0,zero,0\n", "line 3"),
        ("t,x,y,theta\n0,0,0,0\n0,1,0,0\n", "the times t must increase"),
        ("t,x,y,theta\n0,0,0,0\n100,1,0,0\n", "spans 100 s, but the gait runs 8 s"),
    ],
)
def test_a_malformed_series_is_one_line(tmp_path, capsys, csv, message):
    (tmp_path / "m.csv").write_text(csv)
    body = GOOD.replace(
        "[experiments.square]", '[experiments.square]\nseries = { file = "m.csv", sigma_m = 0.01, sigma_rad = 0.1 }'
    )
    assert cli.main(["calibrate", str(targets(tmp_path, body)), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_a_coefficient_derived_unless_given_can_be_fitted(tmp_path):
    """Per-element coefficients (hydro.rear.c_n, the float's hydro.float.mu_n) are free parameters too; their
    range is [0, inf)."""
    spec = load_targets(targets(tmp_path, GOOD.replace("hydro.C_D", "hydro.float.mu_n")))
    assert spec.free[0].path == "hydro.float.mu_n"
    with pytest.raises(ConfigError, match=r"free.hydro.rear.c_n.low: -1 is outside the parameter's range \[0, inf\)"):
        load_targets(targets(tmp_path, GOOD.replace("hydro.C_D", "hydro.rear.c_n").replace("low = 1.0", "low = -1.0")))


def test_a_folder_for_targets_and_a_foreign_out_folder_are_refused(tmp_path, capsys):
    assert cli.main(["calibrate", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert "is a folder" in capsys.readouterr().err
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    path = targets(tmp_path, GOOD)
    assert cli.main(["calibrate", str(path), "--out", str(tmp_path / "out"), "--force"]) == 2
    assert (tmp_path / "out" / "notes.txt").read_text() == "mine"


def test_the_metric_names_are_those_the_runs_produce():
    """METRICS (checked against TARGETS before anything runs) are numbers in the commands' own summaries."""
    gait, _ = run_gait(config.load(dotted={"gait.cycles": 6}))  # steady
    follow, _ = run_follow(config.load(dotted={"follow.plant": "analytic", "follow.path_length_m": 0.2}))
    for command, summary in (("gait", gait), ("follow", follow)):
        produced = metrics(summary)
        for name in METRICS[command]:
            assert isinstance(produced[name], int | float) and not isinstance(produced[name], bool), name


def test_a_diverging_evaluation_is_a_large_residual_and_the_fit_goes_on(tmp_path, monkeypatch):
    """The target wants C_D about 2.4, but evaluations beyond 2.2 'diverge': each is reported and costs
    PENALTY_SIGMA per residual, and the fit ends at a finite point short of them, better than its start."""
    real = commands.run

    def diverging(name, params, **options):
        if params.hydro.C_D > 2.2:
            raise SimulationDiverged("the model blew up", 1.0)
        return real(name, params, **options)

    monkeypatch.setattr(commands, "run", diverging)
    summary = calibration.calibrate(load_targets(targets(tmp_path, GOOD)), workers=1)
    failed = summary["failed_evaluations"]
    assert failed and {f["status"] for f in failed} == {"diverged"}
    assert all(f["at"]["hydro.C_D"] > 2.2 and "the model blew up" in f["error"] for f in failed)
    assert summary["status"] == "completed" and 2.0 < summary["free"][0]["fitted"] <= 2.2
    assert summary["cost_fitted"] < summary["cost_start"]


def test_a_fit_through_the_command_writes_a_report_and_a_loadable_parameter_file(tmp_path, capsys):
    """Two workers; the fitted file, given to --params, sets the fitted value; the report's verdicts."""
    path = targets(tmp_path, GOOD)
    out = tmp_path / "out"
    assert cli.main(["calibrate", str(path), "--out", str(out), "--workers", "2"]) == 0
    assert "calibration completed: hydro.C_D = " in capsys.readouterr().out
    summary = json.loads((out / "calibration.json").read_text())
    fitted = summary["free"][0]["fitted"]
    assert config.load(files=[out / "fitted.toml"]).hydro.C_D == fitted
    assert tomllib.loads((out / "targets.toml").read_text())["free"] == tomllib.loads(GOOD)["free"]
    assert abs(summary["experiments"][0]["targets"][0]["residual_after"]) < 0.01  # one parameter, one target
    assert "Fitted targets: 1 of 1 within 2 sigma" in (out / "calibration.md").read_text()
    assert (out / "figures" / "residuals.png").stat().st_size > 0
    assert cli.main(["calibrate", str(path), "--out", str(out), "--force"]) == 0  # its own outputs replaced


def test_ctrl_c_in_a_fit_reports_the_best_point_reached(tmp_path, monkeypatch):
    """A stop after a few evaluations: status interrupted, exit 130, the best point written (no uncertainty)."""

    def stopped(fun, x0, **kwargs):
        fun(x0)
        fun(np.clip(x0 - 0.2, 0, 1))
        raise KeyboardInterrupt

    monkeypatch.setattr(calibration, "least_squares", stopped)
    out = tmp_path / "out"
    assert cli.main(["calibrate", str(targets(tmp_path, GOOD)), "--out", str(out), "--workers", "1"]) == 130
    summary = json.loads((out / "calibration.json").read_text())
    assert summary["status"] == "interrupted" and summary["free"][0]["sd"] is None
    assert summary["cost_fitted"] <= summary["cost_start"]
    assert config.load(files=[out / "fitted.toml"]).hydro.C_D == summary["free"][0]["fitted"]


@pytest.mark.parametrize("preset", ["paper-sim", "prototype-pool"])
def test_a_shipped_preset_reproduces_its_fit_report(preset):
    """The preset made by calibrate gives, run again, the residuals its fit report in examples/calibration/
    gives, and each fitted target is within 2 sigma or named as missed there. The runs are the same but for
    the machine: numba compiles the analytic kernels for the host's processor (fused multiply-adds or not),
    so LSODA (rtol 1e-8) takes other steps and the runs differ by its global error. Measured on an AMD EPYC
    against the machine that wrote the report: up to 8.4e-6 sigma (8.4e-8 m, paper-sim's total.dy_m after
    ten cycles of a transient); the bound, 1e-4 sigma, is twelve times that and far below what any change of
    a fitted value would move."""
    spec = load_targets(ROOT / "examples" / "calibration" / f"{preset}.toml")
    folder = ROOT / "examples" / "calibration" / preset
    reported = {row["name"]: row for row in json.loads((folder / "calibration.json").read_text())["experiments"]}
    report = (folder / "calibration.md").read_text()
    for experiment in spec.fitted_on:
        dotted = {**experiment.dotted, **({PLANT_PATHS[experiment.command]: spec.plant} if spec.plant else {})}
        result = evaluate(experiment.command, preset, dotted, experiment.series is not None, None, experiment.steady)
        for target, r in zip(reported[experiment.name]["targets"], residuals(experiment, result)):
            assert r == pytest.approx(target["residual_after"], rel=0, abs=1e-4), target
            assert abs(r) <= 2.0 or f"{experiment.name} {target['metric']} ({r:+.1f} sigma" in report


def test_a_value_the_fit_left_just_inside_its_bound_is_at_it():
    """paper-sim's link height ended 2e-6 m below its 0.10 m bound: at it; 1 % of the range inside is not."""
    from purcell_twin.calibration.fit import at_bound

    assert at_bound(0.099998, 0.005, 0.10) and at_bound(0.005001, 0.005, 0.10)
    assert not at_bound(0.099, 0.005, 0.10) and not at_bound(0.05, 0.005, 0.10)
