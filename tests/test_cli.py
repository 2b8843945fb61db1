"""The console command end to end: the README's main job, the motor bench, outputs and refusals."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from purcell_twin import cli
from purcell_twin.runs.follow_score import SCORE_KEYS

FOLLOW_KEYS = {
    *SCORE_KEYS,
    "events",
    "n_translation_primitives",
    "n_rotation_primitives",
    "reached_end",
    "sim_time_s",
    "wall_time_s",
}


def signed_segment_error(xy: np.ndarray, a, b) -> np.ndarray:
    """Distance (m) of points to the segment ab, ends included, positive to its left; written out here."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d = b - a
    u = np.clip((xy - a) @ d / (d @ d), 0.0, 1.0)
    distance = np.linalg.norm(xy - (a + u[:, None] * d), axis=1)
    left = d[0] * (xy[:, 1] - a[1]) - d[1] * (xy[:, 0] - a[0])
    return np.where(left < 0, -distance, distance)


@pytest.mark.slow
def test_follow_with_no_arguments_runs_the_combined_path_on_the_twin(tmp_path, capsys):
    """The README's main job: the twin follows the combined path (45 deg for 0.75 m, then 0 deg for 0.75 m)
    at the case-1 threshold and reaches its end. The summary it prints is the one it writes, and its figures
    are those of the true trajectory it writes, recomputed here: each sample's cross-track error to the
    segment active then (the second from the end of the first primitive after which the follower's estimate
    had passed the corner), their MSE and largest; the events and primitives by kind. The last
    true pose is past the path's end by less than a translation: measured 3.0 cm (a translation primitive
    swims 6.0 cm, so a run stopped one primitive early is short of the end, one that overran is beyond it)."""
    out = tmp_path / "run"
    assert cli.main(["follow", "--json", "-", "--out", str(out)]) == 0
    printed = capsys.readouterr()
    summary = json.loads(printed.out)
    assert FOLLOW_KEYS <= set(summary)
    assert json.loads((out / "summary.json").read_text()) == summary
    assert {"params.toml", "summary.json", "series.npz"} <= {p.name for p in out.iterdir()}
    assert summary["plant"] == "twin" and summary["path"]["spec"] == "combined"
    assert summary["threshold_m"] == 0.10 and summary["reached_end"] and summary["status"] == "completed"
    corner = 0.75 * np.array([math.cos(math.pi / 4), math.sin(math.pi / 4)])
    points = np.array([[0.0, 0.0], corner, corner + [0.75, 0.0]])
    np.testing.assert_allclose(summary["path"]["points_m"], points, atol=1e-12)

    series = np.load(out / "series.npz")
    t, xy = series["t"], series["pose"][:, :2]
    kinds = [e["kind"] for e in summary["events"]]
    assert summary["events_by_kind"] == {k: kinds.count(k) for k in ("segment", "deviation", "anticipated")}
    assert kinds[0] == "segment" and summary["events"][0]["t_s"] == 0.0
    passed = series["estimate_pose"][:, :2] @ corner / 0.75 >= 0.75  # the estimate along the first segment
    switched = series["estimate_t"][np.argmax(passed)]
    assert passed.any() and not passed[0]
    entered = next(e for e in summary["events"] if e["kind"] == "segment" and e["segment"] == 1)
    assert entered["t_s"] >= switched - 1e-9
    second = t > switched + 1e-9
    error = np.where(second, signed_segment_error(xy, points[1], points[2]), signed_segment_error(xy, *points[:2]))
    np.testing.assert_allclose(series["error_m"], error, rtol=0, atol=1e-12)
    assert summary["mse_m2"] == pytest.approx(np.mean(error**2), rel=1e-12)
    assert summary["max_abs_error_m"] == pytest.approx(np.max(np.abs(error)), rel=1e-12)
    names = list(series["primitive_name"])
    assert summary["n_translation_primitives"] == names.count("translate")
    assert summary["n_rotation_primitives"] == names.count("rotate_left") + names.count("rotate_right")
    turning = [name != "translate" for name in names]  # a correction: rotation primitives between translations
    assert summary["n_correction_episodes"] == sum(1 for turn, _ in itertools.groupby(turning) if turn) >= 1
    assert summary["sim_time_s"] == pytest.approx(t[-1]) and summary["time_to_end_s"] == pytest.approx(t[-1])
    past_end = float(xy[-1, 0] - points[2, 0])  # along the last segment, world x
    assert 0.0 < past_end < 0.06, past_end
    line = printed.err.strip().splitlines()
    assert len(line) == 1 and "reached the end" in line[0] and f"MSE {summary['mse_m2'] * 1e4:.1f} cm^2" in line[0]


def test_an_existing_run_folder_is_kept_unless_forced(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "precious.txt").write_text("keep me")
    assert cli.main(["follow", "--plant", "analytic", "--path", "straight", "--out", str(out)]) == 2
    assert "use --force" in capsys.readouterr().err
    assert (out / "precious.txt").read_text() == "keep me"


def test_bad_path_file_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "p.csv"
    bad.write_text("0,0\n")
    assert cli.main(["follow", "--path", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"purcell-twin: error: path file {bad}: expected at least two (x, y) waypoints, got an array of shape (1, 2)"
    ]


@pytest.mark.slow
def test_motor_writes_its_summary_and_figures(tmp_path, capsys):
    """The motor bench's outputs are of its own runs: the parameter file carries the designed gains (it
    reloads with them); the printed line gives the identified gains; each joint's ramp in the series rises
    at the square gait's joint speed 8 A / T (A = pi/4, T = 4 s: pi/2 rad/s), and the summary's lag (the
    mean of reference - angle over the ramp's second half), RMS error and step steady-state error (mean
    |angle - target| over the last 10 % of the record) are the series', recomputed here. The lag is the
    type-1 loop's speed / (K kp) within 20 % (measured 8.9 % and 3.8 % under it, the rear and the front
    motor: the fluid's load, which the linear model leaves out); the full-range step saturates the driver
    at exactly the 6 V supply (measured: 7 % of the record), never beyond."""
    from purcell_twin.settings import config

    out = tmp_path / "motor"
    assert cli.main(["motor", "--out", str(out)]) == 0
    line = capsys.readouterr().out.strip().splitlines()
    summary = json.loads((out / "summary.json").read_text())
    assert {"identification", "design", "twin"} <= set(summary)
    for name in ("motor_step.png", "motor_ramp.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    design, ident = summary["design"], summary["identification"]
    written = config.load(files=[out / "params.toml"])  # the defaults are these gains rounded (4.785, 0.1441)
    assert (written.pd.kp_v_per_rad, written.pd.kd_v_s_per_rad) == (design["kp_v_per_rad"], design["kd_v_s_per_rad"])
    assert len(line) == 1 and f"identified K rear {ident['rear']['K_rad_s_per_v']:.4f}, front" in line[0]
    assert f"Kp {design['kp_v_per_rad']:.3f} V/rad" in line[0]
    series = np.load(out / "series.npz")
    speed = 8 * (math.pi / 4) / 4.0
    for joint in ("rear", "front"):
        t, ref, angle = (series[f"ramp_{joint}_{key}"] for key in ("t", "reference", "angle"))
        moving = (ref > ref.min() + 1e-9) & (ref < ref.max() - 1e-9)
        assert np.polyfit(t[moving], ref[moving], 1)[0] == pytest.approx(speed, rel=1e-9)
        second_half = moving & (t > 0.5 * (t[moving][0] + t[moving][-1]))
        ramp = summary["twin"][joint]["ramp"]
        assert ramp["speed_rad_s"] == pytest.approx(speed, rel=1e-12)
        assert ramp["steady_lag_rad"] == pytest.approx(np.mean((ref - angle)[second_half]), rel=1e-9)
        rms = np.sqrt(np.mean((ref - angle)[moving] ** 2))  # the summary's window has one more sample: 0.14 %
        assert ramp["rms_tracking_error_rad"] == pytest.approx(rms, rel=5e-3)
        assert ramp["steady_lag_rad"] == pytest.approx(
            speed / (design["K_rad_s_per_v"] * design["kp_v_per_rad"]), rel=0.2
        )
        t, ref, angle, volts = (series[f"step_{joint}_{key}"] for key in ("t", "reference", "angle", "voltage"))
        tail = t >= t[-1] - 0.1 * (t[-1] - 0.2)  # the step comes at 0.2 s
        step = summary["twin"][joint]["step"]
        assert step["steady_state_error_rad"] == pytest.approx(np.mean(np.abs(angle - ref[-1])[tail]), rel=1e-9)
        assert np.max(np.abs(volts)) == 6.0 and np.mean(np.abs(volts) == 6.0) > 0.02


def test_a_headless_run_loads_neither_the_viewer_nor_the_plotting_library(tmp_path):
    """rerun and matplotlib take about a second to import between them: a run without --rrd, --spawn,
    --serve or --out does not pay for them (in a new process, where nothing else has loaded them)."""
    import subprocess
    import sys

    script = (
        "import sys; from purcell_twin import cli; "
        "code = cli.main(['follow', '--path', 'straight', '--set', 'follow.path_length_m=0.3', '--json', 'f.json']); "
        "print(code, sorted(m for m in ('rerun', 'matplotlib', 'scipy.stats') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, check=True)
    assert done.stdout.split("\n")[-2] == "0 []", done.stdout


def test_a_correction_is_an_unbroken_run_of_rotation_primitives():
    from purcell_twin.runs.follow_run import correction_episodes

    names = ["rotate_left", "rotate_left", "translate", "rotate_right", "rotate_left", "translate", "translate"]
    assert correction_episodes(names) == 2
    assert correction_episodes([*names, "rotate_right"]) == 3 and correction_episodes(["translate"]) == 0
