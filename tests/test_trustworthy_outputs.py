"""Outputs a user can trust: --force replaces only what a run's manifest lists, unchanged; colliding outputs,
a cluster that does not answer and sweeps that would repeat one run are refused in one line; an interrupted
follow scores its samples right; reproduce's report does not depend on the order its runs finish in."""

from __future__ import annotations

import hashlib
import json
import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from calibration_targets import ONE_PARAMETER

from purcell_twin import cli
from purcell_twin.output import outputs
from purcell_twin.runs.pool import run_pool

GAIT = ["gait", "--cycles", "1"]  # the analytic plant: a fraction of a second


def snapshot(root: Path) -> dict:
    """Every entry under root and the bytes of every file."""
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


def one_line_error(capsys) -> str:
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and err.startswith("purcell-twin: error: "), err
    return err


USERS_FILES = {  # a user's own files, named as runs name theirs
    "report.md": "my notes",
    "table_measurements.csv": "t,x\n0,0\n",
    "calibration.md": "pool day 1",
    "summary.json": '{"status": "mine"}',
    "figures/robot_photo.png": "a photo",
    "recordings/pool_day1.rrd": "RRF2 a real recording",
}


def _users_folder(folder: Path) -> None:
    for name, text in USERS_FILES.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(text)


def _previous_run_then(change):
    def make(folder: Path) -> None:
        assert cli.main([*GAIT, "--out", str(folder)]) == 0
        change(folder)

    return make


REFUSED = [  # (how the folder is made, what the one line names)
    ("the user's files only", _users_folder, "holds calibration.md and no manifest.json"),
    (
        "a run's folder and a user's file",
        _previous_run_then(lambda f: (f / "report.md").write_text("mine")),
        "holds report.md, which no purcell-twin run wrote",
    ),
    (
        "a run's summary edited by the user",
        _previous_run_then(lambda f: (f / "summary.json").write_text('{"edited": true}')),
        "holds summary.json, changed since the run that wrote it",
    ),
    (
        "a run's folder and a user's folder",
        _previous_run_then(lambda f: (f / "figures").mkdir()),
        "holds figures/, a folder no purcell-twin run made",
    ),
    (
        "a run's folder and a user's photo in a subfolder",
        _previous_run_then(lambda f: _photo(f)),
        "holds figures/, a folder no purcell-twin run made",
    ),
    (
        "a manifest naming a file outside its folder",
        _previous_run_then(lambda f: _claim(f, "../outside.txt")),
        "manifest.json there is not a purcell-twin manifest",
    ),
    (
        "a manifest that is not a run's",
        lambda f: (f / "manifest.json").write_text('{"files": {}}'),
        "manifest.json there is not a purcell-twin manifest",
    ),
]


TARGETS = ONE_PARAMETER.replace('"gait.cycles" = 2', '"gait.cycles" = 1')


def _claim(folder: Path, relative: str) -> None:
    """A hand-edited manifest that claims a user's file beside the folder, with its true size and hash."""
    outside = folder / relative
    outside.write_text("the user's")
    manifest = json.loads((folder / "manifest.json").read_text())
    digest = hashlib.sha256(outside.read_bytes()).hexdigest()
    manifest["files"][relative] = {"bytes": outside.stat().st_size, "sha256": digest}
    (folder / "manifest.json").write_text(json.dumps(manifest))


def _photo(folder: Path) -> None:
    (folder / "figures").mkdir()
    (folder / "figures" / "robot_photo.png").write_text("a photo")


@pytest.mark.parametrize("make, message", [c[1:] for c in REFUSED], ids=[c[0] for c in REFUSED])
@pytest.mark.parametrize("command", [GAIT, ["calibrate", "targets.toml"]], ids=["gait", "calibrate"])
def test_force_refuses_a_folder_with_anything_no_run_wrote(tmp_path, monkeypatch, capsys, make, message, command):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "targets.toml").write_text(TARGETS)
    folder = tmp_path / "run"
    folder.mkdir()
    make(folder)
    capsys.readouterr()
    before = snapshot(tmp_path)
    assert cli.main([*command, "--out", "run", "--force"]) == 2
    assert message in one_line_error(capsys)
    assert snapshot(tmp_path) == before


def test_force_replaces_a_previous_runs_own_files_and_only_those(tmp_path, monkeypatch):
    """A follow's folder replaced by a gait's: the follow's error.png (a file gait does not write) goes, and
    the new manifest lists exactly the files there, with their sizes and hashes."""
    monkeypatch.chdir(tmp_path)
    short = ["--plant", "analytic", "--path", "straight", "--set", "follow.path_length_m=0.3"]
    assert cli.main(["follow", *short, "--out", "run"]) == 0
    assert (tmp_path / "run" / "error.png").is_file()
    assert cli.main([*GAIT, "--out", "run", "--force"]) == 0
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    present = {p.relative_to(tmp_path / "run").as_posix() for p in (tmp_path / "run").rglob("*") if p.is_file()}
    assert set(manifest["files"]) == present - {"manifest.json"}
    assert "error.png" not in present and {"summary.json", "trajectory.png", "joints.png"} <= present
    assert manifest["command"] == ["purcell-twin", *GAIT, "--out", "run", "--force"]
    for name, entry in manifest["files"].items():
        assert entry["bytes"] == (tmp_path / "run" / name).stat().st_size


def test_a_loose_json_is_replaced_only_while_unchanged(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main([*GAIT, "--json", "g.json"]) == 0
    assert cli.main([*GAIT, "--json", "g.json"]) == 0  # a run's own, unchanged: replaced
    (tmp_path / "g.json").write_text((tmp_path / "g.json").read_text().replace("completed", "edited"))
    capsys.readouterr()
    before = snapshot(tmp_path)
    assert cli.main([*GAIT, "--json", "g.json"]) == 2
    assert "--json g.json: exists and it changed since the run that wrote it" in one_line_error(capsys)
    assert snapshot(tmp_path) == before


COLLISIONS = [
    (["--json", "x", "--rrd", "x"], "--rrd x: is also --json's file"),
    (["--out", "d", "--rrd", "d/params.toml"], "--rrd d/params.toml: lies in --out d"),
    (["--out", "d", "--json", "d/summary.json"], "--json d/summary.json: lies in --out d"),
    (["--out", "d", "--json", "d"], "--json d: lies in --out d"),
    (["--json", "manifest.json"], "--json manifest.json: manifest.json is the name of a run's manifest"),
]


@pytest.mark.parametrize("extra, message", COLLISIONS, ids=[" ".join(c[0]) for c in COLLISIONS])
def test_colliding_outputs_are_refused(tmp_path, monkeypatch, capsys, extra, message):
    monkeypatch.chdir(tmp_path)
    assert cli.main([*GAIT, *extra]) == 2
    assert message in one_line_error(capsys)
    assert not list(tmp_path.iterdir())


def test_files_get_the_users_umask(tmp_path, monkeypatch):
    """JSON, TOML, NPZ and PNG alike: 0640 under umask 027 (mkstemp alone gives 0600)."""
    monkeypatch.chdir(tmp_path)
    previous = os.umask(0o027)
    try:
        assert cli.main([*GAIT, "--out", "run", "--json", "g.json"]) == 0
    finally:
        os.umask(previous)
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert {p.suffix for p in files} >= {".json", ".toml", ".npz", ".png"}
    assert {p.name: stat.S_IMODE(p.stat().st_mode) for p in files} == {p.name: 0o640 for p in files}


def test_the_gait_line_gives_the_steady_figure_and_says_so(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["gait", "--cycles", "6", "--json", "g.json"]) == 0
    steady = json.loads((tmp_path / "g.json").read_text())["steady"]
    line = capsys.readouterr().out
    assert steady["cycles"] == [4, 6]
    figures = f"{steady['dx_per_cycle_m'] * 1000:.2f} mm, speed {steady['speed_mps'] * 100:.2f} cm/s"
    assert f"steady dx per cycle {figures} (mean of cycles 4-6" in line
    assert cli.main(["gait", "--plant", "twin", "--cycles", "6", "--json", "t.json"]) == 0
    steady = json.loads((tmp_path / "t.json").read_text())["steady"]
    assert f"cost of transport {steady['cost_of_transport']:.3g} (mean of cycles 4-6" in capsys.readouterr().out


# -- sweeps ---------------------------------------------------------------------------------------------------
def _sweep(tmp_path: Path, text: str) -> str:
    path = tmp_path / "s.toml"
    path.write_text(text)
    return str(path)


UNREAD = [
    ('command = "gait"\n[axes]\n"follow.threshold_m" = [0.1, 0.2]\n', "axes.follow.threshold_m: gait does not read"),
    ('command = "compare"\n[axes]\n"mocap.seed" = [0, 1]\n', "axes.mocap.seed: compare does not read"),
    ('command = "follow"\n[base]\n"gait.period_s" = 2.0\n[axes]\n"hydro.C_D" = [1, 2]\n', "base.gait.period_s"),
]


@pytest.mark.parametrize("text, message", UNREAD, ids=[m for _, m in UNREAD])
def test_a_sweep_over_a_parameter_its_command_does_not_read_is_refused(tmp_path, capsys, text, message):
    assert cli.main(["sweep", _sweep(tmp_path, text), "--out", str(tmp_path / "out")]) == 2
    assert message in one_line_error(capsys)
    assert not (tmp_path / "out").exists()


DASK = [
    ("tcp://127.0.0.1:1", "--scheduler tcp://127.0.0.1:1: no dask scheduler answered there"),
    ("garbage", "--scheduler garbage: not a scheduler address"),
]


@pytest.mark.parametrize("scheduler, message", DASK, ids=[s for s, _ in DASK])
def test_a_dask_scheduler_that_does_not_answer_is_one_line_and_nothing_written(tmp_path, capsys, scheduler, message):
    spec = _sweep(tmp_path, 'command = "gait"\n[axes]\n"hydro.C_D" = [1.0, 2.0]\n')
    start = time.monotonic()
    assert cli.main(["sweep", spec, "--executor", "dask", "--scheduler", scheduler, "--out", str(tmp_path / "o")]) == 2
    assert time.monotonic() - start < 10.0
    assert message in one_line_error(capsys)
    assert not (tmp_path / "o").exists()


def test_dask_not_installed_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now raises ImportError
    spec = _sweep(tmp_path, 'command = "gait"\n[axes]\n"hydro.C_D" = [1.0, 2.0]\n')
    argv = ["sweep", spec, "--executor", "dask", "--scheduler", "tcp://127.0.0.1:8786", "--out", str(tmp_path / "o")]
    assert cli.main(argv) == 2
    assert "dask.distributed is not installed (pip install 'purcell-twin[cluster]')" in one_line_error(capsys)
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_a_sweep_resumes_in_its_own_folder_only(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    spec = _sweep(tmp_path, 'command = "gait"\n[base]\n"gait.cycles" = 1\n[axes]\n"hydro.C_D" = [1.0, 2.0]\n')
    assert cli.main(["sweep", spec, "--out", "o"]) == 0
    assert cli.main(["sweep", spec, "--out", "o"]) == 0  # resumed: both runs skipped as finished
    assert "2 finished before" in capsys.readouterr().out
    (tmp_path / "o" / "notes.txt").write_text("mine")
    assert cli.main(["sweep", spec, "--out", "o"]) == 2
    assert "holds notes.txt, which no purcell-twin run wrote" in one_line_error(capsys)


# -- the order of a pool's results ----------------------------------------------------------------------------
def _sleep_then(value: int, seconds: float) -> int:
    time.sleep(seconds)
    return value


def test_a_pools_results_come_in_the_order_of_its_jobs_not_of_their_finishing():
    jobs = {f"job{k}": (_sleep_then, k, 0.3 - 0.1 * k) for k in range(3)}  # the last submitted finishes first
    finished = []
    results = run_pool(jobs, 3, on_result=lambda key, _: finished.append(key))
    assert list(results) == ["job0", "job1", "job2"] and finished != list(results)


def test_report_tables_escape_a_bar_in_a_cell(tmp_path):
    from purcell_twin.paper.reproduce import write_table

    folder = outputs.prepare(tmp_path / "r", False, ["test"])
    md = write_table(folder, "t", ["plant", "max |e| (m)"], [["twin", 0.5]])
    assert md.splitlines()[0] == "| plant | max \\|e\\| (m) |"
    assert (tmp_path / "r" / "t.csv").read_bytes() == b"plant,max |e| (m)\r\ntwin,0.5\r\n"
    assert "t.csv" in json.loads((tmp_path / "r" / "manifest.json").read_text())["files"]


@pytest.mark.slow
def test_reproduce_twice_gives_the_same_report_and_tables(tmp_path):
    """Two runs on two workers (their runs finish in different orders): report.md and every CSV the same to
    the byte; the timing is in timings.json."""
    for name in ("a", "b"):
        done = subprocess.run(
            [sys.executable, "-m", "purcell_twin.cli", "reproduce", "--quick", "--workers", "2", "--out", name],
            cwd=tmp_path,
            capture_output=True,
            text=True,
        )
        assert done.returncode == 0, done.stderr
    names = sorted(p.name for p in (tmp_path / "a").iterdir() if p.suffix in (".md", ".csv"))
    assert "report.md" in names and len(names) >= 5
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    assert json.loads((tmp_path / "a" / "timings.json").read_text())["wall_time_s"] > 0


# -- an interrupted follow ------------------------------------------------------------------------------------
STOP_INSIDE_THE_PRIMITIVE_AFTER_THE_FIRST_SEGMENT_CHANGE = """
import os, signal, sys
from controllers.follower import EventTriggeredFollower
from purcell_twin import cli
from twin.twin_plant import TwinPlant

event, batch, changed = EventTriggeredFollower._event, TwinPlant._compiled_periods, []

def note_the_segment_change(self, log, t, kind):
    event(self, log, t, kind)
    changed.append(kind == "segment" and self.segment >= 1)

def stop_after_one_batch(self, *args):
    filled = batch(self, *args)
    if any(changed):  # half a second into the next primitive: a stop request, seen before the next batch
        os.kill(os.getpid(), signal.{signal})
    return filled

EventTriggeredFollower._event = note_the_segment_change
TwinPlant._compiled_periods = stop_after_one_batch
sys.exit(cli.main(sys.argv[1:]))
"""


@pytest.mark.slow
@pytest.mark.parametrize("sig, code, status", [("SIGTERM", 143, "terminated"), ("SIGINT", 130, "interrupted")])
def test_an_interrupted_follow_scores_its_samples_on_the_segment_then_active(tmp_path, sig, code, status):
    """Stopped in the primitive after the combined path's second segment begins: the samples of that
    unfinished primitive are scored on the second segment (scored on the first, max |e| was 5-7 m)."""
    script = STOP_INSIDE_THE_PRIMITIVE_AFTER_THE_FIRST_SEGMENT_CHANGE.replace("{signal}", sig)
    argv = ["follow", "--plant", "twin", "--path", "combined", "--out", "run"]
    done = subprocess.run([sys.executable, "-c", script, *argv], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == code, done.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == status and summary["stopped_in"] == "path"
    assert summary["max_abs_error_m"] < 0.5 and summary["mse_m2"] < 0.01
    series = dict(__import__("numpy").load(tmp_path / "run" / "series.npz"))
    assert series["segment"][-1] == 1 and abs(series["error_m"][-1]) < 0.5
    assert series["t"][-1] > summary["events"][-1]["t_s"]  # the run went on into the unfinished primitive


# -- what a careless user found -------------------------------------------------------------------------------
def test_a_file_that_appears_in_the_folder_during_the_run_is_kept_and_the_run_stops(tmp_path, monkeypatch, capsys):
    """The user saves joints.png into the run's folder while it runs: the run does not write over it."""
    from purcell_twin.output import figures

    monkeypatch.chdir(tmp_path)
    joints = figures.joints

    def the_user_saves_first(series, path, period_s):
        path.write_bytes(b"the user's own picture")
        return joints(series, path, period_s)

    monkeypatch.setattr(figures, "joints", the_user_saves_first)
    assert cli.main([*GAIT, "--out", "run"]) == 2
    assert "run/joints.png: a file appeared there while the run was writing its outputs; it is kept" in (
        one_line_error(capsys)
    )
    assert (tmp_path / "run" / "joints.png").read_bytes() == b"the user's own picture"
    assert "joints.png" not in json.loads((tmp_path / "run" / "manifest.json").read_text())["files"]


def test_a_stop_asked_for_after_the_last_check_point_still_says_so(tmp_path, monkeypatch, capsys):
    """Ctrl-C while the figures are drawn: the outputs are finished (they are whole) and the exit code is
    130, not 0."""
    import signal

    from purcell_twin.output import figures

    monkeypatch.chdir(tmp_path)
    trajectory = figures.trajectory

    def interrupted_while_drawing(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # the handler only asks for a stop
        return trajectory(*args, **kwargs)

    monkeypatch.setattr(figures, "trajectory", interrupted_while_drawing)
    assert cli.main([*GAIT, "--out", "run"]) == 130
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["status"] == "completed"


def test_runs_writing_loose_files_into_one_folder_at_once_keep_every_entry(tmp_path):
    """Eight writers record their files in the folder's manifest at once: the lock keeps every entry."""
    import threading

    files = [outputs.prepare_file(str(tmp_path / f"j{k}.json"), "--json", ["test"]).create() for k in range(8)]
    barrier = threading.Barrier(len(files))

    def write(f):
        barrier.wait()
        f.write_json({"status": "completed", "k": f.path.name})

    threads = [threading.Thread(target=write, args=(f,)) for f in files]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    manifest = json.loads((tmp_path / ".purcell-twin-manifest.json").read_text())
    assert sorted(manifest["files"]) == sorted(f.path.name for f in files)


def test_a_recording_grows_under_a_hidden_name_and_is_moved_into_place_whole(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main([*GAIT, "--rrd", "g.rrd"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [".purcell-twin-manifest.json", "g.rrd"]
    manifest = json.loads((tmp_path / ".purcell-twin-manifest.json").read_text())
    assert manifest["files"]["g.rrd"]["sha256"] == hashlib.sha256((tmp_path / "g.rrd").read_bytes()).hexdigest()


REFUSED_BEFORE_ANYTHING_IS_MADE = [
    (["--json", "new/x.json", "--rrd", "new2/y.rrd", "--out", "full"], "--out full: the folder exists and is not"),
    (["--json", "-", "--rrd", "-"], "--rrd -: standard output takes the JSON summary (--json -)"),
]


@pytest.mark.parametrize("extra, message", REFUSED_BEFORE_ANYTHING_IS_MADE, ids=["full out", "rrd to stdout"])
def test_a_refused_run_makes_no_folder_and_no_file(tmp_path, monkeypatch, capsys, extra, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "mine.txt").write_text("mine")
    before = snapshot(tmp_path)
    assert cli.main([*GAIT, *extra]) == 2
    assert message in one_line_error(capsys)
    assert snapshot(tmp_path) == before


def test_params_from_standard_input():
    done = subprocess.run(
        [sys.executable, "-m", "purcell_twin.cli", "params", "--params", "-"],
        input="[hydro]\nC_D = 1.7\n",
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "C_D = 1.7" in done.stdout.splitlines()


def test_a_sweep_folder_whose_sweep_toml_is_not_text_is_another_sweep(tmp_path, capsys):
    spec = _sweep(tmp_path, 'command = "gait"\n[base]\n"gait.cycles" = 1\n[axes]\n"hydro.C_D" = [1.0, 2.0]\n')
    assert cli.main(["sweep", spec, "--out", str(tmp_path / "o")]) == 0
    with open(tmp_path / "o" / "sweep.toml", "ab") as fh:
        fh.write(b"\xff\xfe")
    capsys.readouterr()
    assert cli.main(["sweep", spec, "--out", str(tmp_path / "o")]) == 2
    assert "holds another sweep (sweep.toml differs)" in one_line_error(capsys)


def test_a_server_that_accepts_and_never_answers_is_refused_within_10_s(tmp_path, capsys):
    import socket
    import threading

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    accepted: list = []
    threading.Thread(target=lambda: accepted.append(listener.accept()), daemon=True).start()
    address = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    spec = _sweep(tmp_path, 'command = "gait"\n[axes]\n"hydro.C_D" = [1.0, 2.0]\n')
    start = time.monotonic()
    try:
        argv = ["sweep", spec, "--executor", "dask", "--scheduler", address, "--out", str(tmp_path / "o")]
        assert cli.main(argv) == 2
    finally:
        listener.close()
    assert time.monotonic() - start < 10.0
    assert "no dask scheduler answered there within 6 s" in one_line_error(capsys)
    assert not (tmp_path / "o").exists()
