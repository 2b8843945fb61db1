"""Users' files are never lost and bad input is one line before any work: --force, output paths, options
that do not apply, sizes, SIGTERM and Ctrl-C."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from rerun.chunk import RrdReader

from purcell_twin import cli

SHORT = ["--plant", "analytic", "--path", "straight", "--set", "follow.path_length_m=0.3"]


@pytest.fixture
def workspace(tmp_path, monkeypatch):
    """A folder of a user's things, the current folder of the test: a file, a folder with a precious file,
    a link to that folder, an empty CSV, a folder named like a CSV, a JSON that is no summary."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("data")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "precious.txt").write_text("keep me")
    (tmp_path / "link").symlink_to("other")
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "dir.csv").mkdir()
    (tmp_path / "notes.json").write_text('{"mine": true}\n')
    return tmp_path


def snapshot(root: Path) -> dict:
    """Every entry under root and the bytes of every file."""
    return {
        str(p.relative_to(root)): (p.read_bytes() if p.is_file() and not p.is_symlink() else p.is_dir())
        for p in sorted(root.rglob("*"))
    }


BAD_INPUT = [  # (arguments, what the one line must say)
    (["gait", "--preset", "purcell-classic", "--plant", "twin", "--out", "r"], "sim.regime = stokes: the analytic"),
    (["follow", "--preset", "purcell-classic", "--plant", "twin", "--out", "r"], "twin (MuJoCo) is always inertial"),
    (["gait", "--out", "afile/x"], "--out afile/x: cannot create the folder"),
    (["gait", "--out", "/proc/x"], "--out /proc/x: cannot create the folder"),
    (["gait", "--json", "other"], "--json other: is a folder"),
    (["gait", "--json", "/proc/x.json"], "--json /proc/x.json: cannot write there"),
    (["gait", "--json", "notes.json"], "--json notes.json: exists and no purcell-twin run wrote it"),
    (["gait", "--rrd", "other"], "--rrd other: is a folder"),
    (["gait", "--rrd", "/proc/r.rrd"], "--rrd /proc/r.rrd: cannot write there"),
    (["gait", "--rrd", "afile"], "--rrd afile: exists and no purcell-twin run wrote it"),
    (["follow", "--seed", "-1"], "mocap.seed = -1 is out of range: valid [0, "),
    (["reproduce", "--workers", "-1", "--out", "rep"], "--workers -1: expected 1 to "),
    (["reproduce", "--workers", "0", "--out", "rep"], "--workers 0: expected 1 to "),
    (["reproduce", "--presets", "prototype,nope", "--out", "rep"], "--presets: 'nope' is not a preset"),
    (["calibrate", "other", "--out", "cal"], "TARGETS other: is a folder"),
    (["calibrate", "nowhere.toml", "--out", "cal"], "TARGETS nowhere.toml: no such file"),
    (["calibrate", "notes.json", "--out", "cal", "--workers", "0"], "--workers 0: expected 1 to "),
    (["follow", "--serve", "--bind", "nonsense.invalid"], "--bind nonsense.invalid: this machine cannot listen"),
    (["gait", "--bind", "0.0.0.0"], "--bind does not apply here"),
    (["gait", "--out", "link", "--force"], "--out link: is a symbolic link"),
    (["gait", "--out", "other", "--force"], "--out other: holds precious.txt and no manifest.json"),
    (["gait", "--out", "other"], "--out other: the folder exists and is not empty"),
    (["gait", "--out", ".", "--force"], "--out .: is the current folder"),
    (["gait", "--out", "/", "--force"], "--out /: is a filesystem root"),
    (["gait", "--force"], "--force does not apply here"),
    (["gait", "--corners", "0.1,0.2;0.3,0.4;0.5,0.1"], "--corners does not apply here"),
    (["gait", "--regime", "stokes", "--plant", "twin"], "--regime does not apply here"),
    (["gait", "--hydro", "native"], "--hydro does not apply here"),
    (["follow", "--hydro", "native", "--plant", "analytic"], "--hydro does not apply here"),
    (["follow", "--open-loop", "--threshold", "0.2"], "--threshold does not apply here"),
    (["follow", "--open-loop", "--correction", "steer"], "--correction does not apply here"),
    (["gait", "--out", ""], "--out '': give a folder name"),
    (["gait", "--json", ""], "--json '': give a file name"),
    (["gait", "--rrd", ""], "--rrd '': give a file name"),
    (["gait", "--params", "other"], "--params other: is a folder"),
    (["gait", "--params", "nowhere.toml"], "--params nowhere.toml: no such file"),
    (["gait", "--params", "notes.json"], "unknown key 'mine'"),
    (["follow", "--path", "dir.csv"], "follow.path = 'dir.csv': is a folder"),
    (["follow", "--path", "empty.csv"], "path file empty.csv: holds no waypoints"),
    (["follow", "--path", "nowhere.csv"], "path file nowhere.csv: no such file"),
    (["gait", "--cycles", "100000", "--set", "sim.sample_rate_hz=1000"], "gait.cycles = 100000: the run's record"),
    (["compare", "--cycles", "100000"], "gait.cycles = 100000: the run's record"),
    (
        ["follow", "--set", "follow.time_limit_s=1e6", "--set", "sim.sample_rate_hz=1000"],
        "follow.time_limit_s = 1e+06: the run's record",
    ),
    (["gait", "--set", "sim.timestep_s=0.0015"], "sim.timestep_s = 0.0015 s must divide the PD period"),
    (["gait", "--cycles", "-3"], "gait.cycles = -3 is out of range: valid [1, 100000]"),
    (["gait", "--set", "follow.threshold_m=0.3"], "--set follow.threshold_m does not apply here: gait does not"),
    (["follow", "--set", "gait.period_s=3", "--out", "r"], "--set gait.period_s does not apply here: follow does not"),
    (
        ["gait", "--plant", "twin", "--period", "3.48608", "--out", "r"],
        "gait.period_s = 3.48608 s is not a whole number of the twin's control periods (1/pd.rate_hz = 0.005 s): "
        "3.485 s or 3.49 s",
    ),
]


@pytest.mark.parametrize("argv, message", BAD_INPUT, ids=[" ".join(a) for a, _ in BAD_INPUT])
def test_bad_input_is_one_line_before_any_work_and_nothing_changes(workspace, capsys, argv, message):
    before = snapshot(workspace)
    assert cli.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("purcell-twin: error: ") and message in err, err
    assert snapshot(workspace) == before


@pytest.mark.slow
def test_force_replaces_a_previous_runs_outputs_and_nothing_else(workspace, capsys):
    run = workspace / "run"
    assert cli.main(["compare", "--cycles", "1", "--out", str(run)]) == 0
    assert cli.main(["follow", *SHORT, "--out", str(run), "--force"]) == 0
    assert not (run / "comparison.png").exists()  # the compare's own figure, which follow does not write
    assert {"summary.json", "series.npz", "params.toml", "error.png"} <= {p.name for p in run.iterdir()}
    (run / "precious.txt").write_text("keep me")
    before = snapshot(workspace)
    assert cli.main(["follow", *SHORT, "--out", str(run), "--force"]) == 2
    assert "holds precious.txt, which no purcell-twin run wrote" in capsys.readouterr().err
    assert snapshot(workspace) == before
    checkout = workspace / "checkout"
    (checkout / ".git").mkdir(parents=True)
    assert cli.main(["follow", *SHORT, "--out", str(checkout), "--force"]) == 2
    assert (checkout / ".git").is_dir()


def test_force_refuses_the_home_folder(workspace, monkeypatch, capsys):
    home = workspace / "home"
    home.mkdir()
    (home / "summary.json").write_text("{}")  # even one holding only names that runs write
    monkeypatch.setenv("HOME", str(home))
    assert cli.main(["gait", "--out", str(home), "--force"]) == 2
    assert "is the home folder" in capsys.readouterr().err
    assert (home / "summary.json").read_text() == "{}"


def test_a_previous_summary_or_recording_is_replaced(workspace):
    assert cli.main(["gait", "--cycles", "1", "--json", "g.json", "--rrd", "g.rrd"]) == 0
    first = (workspace / "g.rrd").stat().st_size
    assert cli.main(["gait", "--cycles", "2", "--json", "g.json", "--rrd", "g.rrd"]) == 0
    assert len(json.loads((workspace / "g.json").read_text())["per_cycle"]) == 2
    assert (workspace / "g.rrd").stat().st_size > first


def test_params_json_is_loadable(workspace, capsys):
    assert cli.main(["params", "--format", "json", "--set", "hydro.C_D=1.7"]) == 0
    (workspace / "p.json").write_text(capsys.readouterr().out)
    assert cli.main(["params", "--params", "p.json"]) == 0
    assert "C_D = 1.7" in capsys.readouterr().out


@pytest.mark.slow
def test_a_run_folder_reruns_its_run_bit_for_bit(workspace, monkeypatch, capsys):
    """params.toml holds the plant, the seed and the path's waypoints themselves: rerun from another
    folder (where the relative path file does not exist), the summary is the same but for the wall time."""
    (workspace / "pool.csv").write_text("x,y\n0,0\n0.2,0.05\n0.35,0\n")
    argv = [
        "follow",
        "--plant",
        "analytic",
        "--path",
        "pool.csv",
        "--seed",
        "5",
        "--mocap-loss",
        "0.2",
        "--mocap-noise",
        "0.004",
        "--out",
        "run",
        "--json",
        "-",
    ]
    assert cli.main(argv) == 0
    first = json.loads(capsys.readouterr().out)
    elsewhere = workspace / "other"
    monkeypatch.chdir(elsewhere)
    assert cli.main(["follow", "--params", str(workspace / "run" / "params.toml"), "--json", "-"]) == 0
    again = json.loads(capsys.readouterr().out)
    for summary in (first, again):
        summary.pop("wall_time_s")
    assert again == first
    assert first["plant"] == "analytic" and first["seed"] == 5 and first["path"]["spec"] == "waypoints"


def test_a_follow_stopped_in_the_characterisation_still_writes_its_summary(workspace, monkeypatch, capsys):
    from twin.plant import AnalyticPlant

    original, calls = AnalyticPlant.advance, {"n": 0}

    def stop_on_the_fourth(self, duration_s):
        calls["n"] += 1
        if calls["n"] == 4:  # the second cycle of the second of the four primitives being characterised
            raise KeyboardInterrupt
        original(self, duration_s)

    monkeypatch.setattr(AnalyticPlant, "advance", stop_on_the_fourth)
    assert cli.main(["follow", *SHORT, "--out", "run", "--rrd", "run.rrd"]) == 130
    summary = json.loads((workspace / "run" / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["stopped_in"] == "characterisation"
    assert summary["mse_m2"] is None and summary["primitives"] == {}
    assert len(np.load(workspace / "run" / "series.npz")["t"]) > 1  # what the plant recorded
    assert list(RrdReader(str(workspace / "run.rrd")).stream())


def test_a_counter_current_stalls_the_follower_early(workspace, capsys):
    argv = ["follow", *SHORT, "--set", "fluid.current_x_mps=-0.1", "--set", "follow.stall_primitives=6", "--json", "-"]
    assert cli.main(argv) == 0
    out, err = capsys.readouterr()
    summary = json.loads(out)
    assert summary["status"] == "stalled" and not summary["reached_end"]
    assert summary["sim_time_s"] < 60.0  # far below follow.time_limit_s (400 s)
    assert "stalled" in err


@pytest.mark.parametrize("loop", ["compiled", "python"])
def test_a_diverged_gait_reports_only_its_whole_cycles(workspace, monkeypatch, loop):
    """A state that blows up in the third 4 s cycle (800 control periods each), on either loop: MuJoCo's
    warning stops the run, and the summary holds the two whole cycles before."""
    from twin.twin_plant import TwinPlant

    calls = {"n": 0}

    def blow_up_at(period: int, periods_now: int, plant) -> None:
        if calls["n"] < period <= calls["n"] + periods_now:
            plant.data.qvel[0] = np.nan
        calls["n"] += periods_now

    if loop == "python":
        one_period = TwinPlant._control_period

        def python_period(self):
            blow_up_at(2000, 1, self)
            one_period(self)

        monkeypatch.setattr(TwinPlant, "_control_period", python_period)
    else:
        batch = TwinPlant._compiled_periods

        def compiled_batch(self, k0, m, every, row):
            blow_up_at(2000, m, self)
            return batch(self, k0, m, every, row)

        monkeypatch.setattr(TwinPlant, "_compiled_periods", compiled_batch)
    assert cli.main(["gait", "--plant", "twin", "--cycles", "5", "--set", f"sim.loop={loop}", "--out", "run"]) == 3
    summary = json.loads((workspace / "run" / "summary.json").read_text())
    series = np.load(workspace / "run" / "series.npz")
    assert summary["status"].startswith("diverged") and len(summary["per_cycle"]) == 2
    assert series["t"][-1] == pytest.approx(8.0)
    assert summary["total"]["dx_m"] == pytest.approx(series["pose"][-1, 0] - series["pose"][0, 0])
    assert abs(summary["total"]["dx_m"]) < 0.2 and abs(summary["total"]["dtheta_rad"]) < 1.0


# -- signals, in a child process as a user's shell or scheduler would send them ------------------------------
def start(argv: list[str], cwd: Path) -> subprocess.Popen:
    """The command in its own process group, with Ctrl-C's default action (a test runner may ignore it)."""

    def child():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.setpgrp()

    return subprocess.Popen(
        [sys.executable, "-m", "purcell_twin.cli", *argv],
        cwd=cwd,
        preexec_fn=child,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def kill_all(processes) -> None:
    """End what a test started, whatever is still running of it."""
    for p in processes:
        with contextlib.suppress(psutil.NoSuchProcess, ProcessLookupError):
            p.kill()


def wait_for(condition, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.05)


@pytest.mark.slow
def test_sigterm_stops_a_served_run_cleanly_and_ends_the_servers(workspace):
    proc = start(
        ["follow", "--plant", "analytic", "--set", "follow.path_length_m=20", "--serve", "--out", "run"], workspace
    )
    servers = []
    try:
        line = proc.stderr.readline()
        assert "web viewer at" in line
        servers = psutil.Process(proc.pid).children(recursive=True)
        assert servers
        time.sleep(1.0)  # on the path by now
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 143
    finally:
        kill_all([proc, *servers])  # a failed test leaves nothing running
    summary = json.loads((workspace / "run" / "summary.json").read_text())
    assert summary["status"] == "terminated"
    assert not [p for p in servers if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]


@pytest.mark.slow
def test_ctrl_c_stops_reproduce_at_once_with_valid_files_or_none(workspace):
    proc = start(["reproduce", "--quick", "--workers", "2", "--out", "rep"], workspace)
    workers = []
    try:
        wait_for(lambda: len(list((workspace / "rep" / "recordings").glob("*.rrd*"))) >= 1)
        workers = psutil.Process(proc.pid).children(recursive=True)
        assert len(workers) == 2
        start_s = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=10) == 130
    finally:
        kill_all([proc, *workers])  # a failed test leaves nothing running
    # alone it stops in 0.1-0.2 s (measured); the bound leaves room for a loaded machine and still fails a
    # run that finishes its queued jobs first (the quick study takes over 10 s more)
    assert time.monotonic() - start_s < 5.0
    wait_for(lambda: not any(p.is_running() and p.status() != psutil.STATUS_ZOMBIE for p in workers), 5.0)
    recordings = list((workspace / "rep" / "recordings").iterdir())
    assert all(p.suffix == ".rrd" for p in recordings)
    for p in recordings:
        assert list(RrdReader(str(p)).stream())
    assert not (workspace / "rep" / "report.md").exists()
