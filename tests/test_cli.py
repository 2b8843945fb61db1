"""The console command end to end: the README's main job, the motor bench, outputs and refusals."""

from __future__ import annotations

import json

import pytest

from purcell_twin import cli
from purcell_twin.follow_score import SCORE_KEYS

FOLLOW_KEYS = {
    *SCORE_KEYS,
    "events",
    "n_translation_primitives",
    "n_rotation_primitives",
    "reached_end",
    "sim_time_s",
    "wall_time_s",
}


@pytest.mark.slow
def test_follow_with_no_arguments_runs_the_combined_path_on_the_twin(tmp_path, capsys):
    out = tmp_path / "run"
    assert cli.main(["follow", "--json", "-", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert FOLLOW_KEYS <= set(summary)
    assert summary["plant"] == "twin" and summary["path"]["spec"] == "combined"
    assert summary["threshold_m"] == 0.10 and summary["reached_end"]
    assert all(set(e) >= {"t_s", "kind", "error_m"} for e in summary["events"])
    assert json.loads((out / "summary.json").read_text()) == summary
    assert {"params.toml", "summary.json", "series.npz"} <= {p.name for p in out.iterdir()}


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
def test_motor_writes_its_summary_and_figures(tmp_path):
    out = tmp_path / "motor"
    assert cli.main(["motor", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert {"identification", "design", "twin"} <= set(summary)
    for name in ("motor_step.png", "motor_ramp.png"):
        assert (out / name).stat().st_size > 10_000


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
