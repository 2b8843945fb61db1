"""Issue #20: the rerun viewer dies with its parent, strict JSON out, bounded input files and waypoints."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest
from calibration_targets import ONE_PARAMETER
from fake_viewer import SCRIPT as FAKE_VIEWER_SCRIPT

from purcell_twin import cli
from purcell_twin.output import viewer
from purcell_twin.settings import input_files
from twin import waypoints
from twin.errors import ConfigError

LINUX_ONLY = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG, DISPLAY: Linux")


def strict_json(text: str):
    """``text`` parsed as strict JSON: NaN, Infinity and -Infinity are refused."""

    def refuse(constant: str):
        raise ValueError(f"not strict JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def error_line(capsys) -> str:
    """The one line a refused command printed on stderr."""
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    return err.strip()


def gone(pid: int) -> bool:
    """Whether the process has ended (a zombie no one has reaped yet counts as ended)."""
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


# --- the rerun viewer ------------------------------------------------------------------------------------------


def test_the_rerun_binary_is_the_bundled_executable_not_its_python_launcher():
    found = Path(viewer._rerun_executable("--serve"))
    assert found.is_file() and os.access(found, os.X_OK)
    assert found.read_bytes()[:2] != b"#!"  # a binary, not the launcher script that runs it as a child


def _no_bundled_binary(monkeypatch, tmp_path):
    monkeypatch.setattr(viewer.importlib.util, "find_spec", lambda name: None)
    monkeypatch.setattr(viewer.sys, "executable", str(tmp_path / "python"))


def _beside_the_interpreter(monkeypatch, tmp_path):
    _no_bundled_binary(monkeypatch, tmp_path)
    (tmp_path / "rerun").write_text("")
    (tmp_path / "rerun").chmod(0o755)
    return tmp_path / "rerun"


def _on_path(monkeypatch, tmp_path):
    _no_bundled_binary(monkeypatch, tmp_path)
    folder = tmp_path / "bin"
    folder.mkdir()
    (folder / "rerun").write_text("")
    (folder / "rerun").chmod(0o755)
    monkeypatch.setenv("PATH", str(folder))
    return folder / "rerun"


def _nowhere(monkeypatch, tmp_path):
    _no_bundled_binary(monkeypatch, tmp_path)
    monkeypatch.setenv("PATH", str(tmp_path))


@pytest.mark.parametrize("setup", [_beside_the_interpreter, _on_path, _nowhere], ids=lambda f: f.__name__[1:])
def test_the_rerun_binary_is_looked_up_beside_the_interpreter_then_on_path(setup, monkeypatch, tmp_path):
    expected = setup(monkeypatch, tmp_path)
    if expected is None:
        with pytest.raises(ConfigError, match=r"^--spawn: the rerun viewer binary was not found"):
            viewer._rerun_executable("--spawn")
    else:
        assert viewer._rerun_executable("--spawn") == str(expected)


SERVER_CHILD = """
import time
from purcell_twin.output.viewer import WebViewerServer
server = WebViewerServer()
print(server.process.pid, flush=True)
time.sleep(60)
"""


@LINUX_ONLY
def test_a_web_viewer_server_ends_when_its_parent_is_killed():
    """SIGKILL leaves the parent no chance to stop its server: the kernel's parent-death signal ends it."""
    parent = subprocess.Popen([sys.executable, "-c", SERVER_CHILD], stdout=subprocess.PIPE, text=True)
    left: list[psutil.Process] = []
    try:
        pid = int(parent.stdout.readline())
        server = psutil.Process(pid)
        left = [server, *server.children(recursive=True)]
        parent.kill()
        parent.wait()
        deadline = time.monotonic() + 5.0
        while not all(gone(p.pid) for p in left) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert [p.pid for p in left if not gone(p.pid)] == []
    finally:
        parent.kill()
        parent.wait()
        parent.stdout.close()
        for p in left:
            if not gone(p.pid):
                p.kill()


def test_stopping_a_server_again_or_after_it_ended_does_nothing():
    with viewer.WebViewerServer() as server:
        server.stop()  # and again on leaving the block
    assert server.process.poll() is not None
    ended = viewer.WebViewerServer.__new__(viewer.WebViewerServer)
    ended.process = subprocess.Popen(["true"], start_new_session=True)
    ended.process.wait()
    ended.process.poll = lambda: None  # polled while it still ran: it ended before the signal reached it
    ended.stop()


@LINUX_ONLY
@pytest.mark.parametrize(
    "display, wayland, refused",
    [(None, None, True), ("", "", True), (":0", None, False), (None, "wayland-0", False)],
)
def test_spawn_is_refused_without_a_display(display, wayland, refused, monkeypatch):
    for name, value in (("DISPLAY", display), ("WAYLAND_DISPLAY", wayland)):
        if value is None:
            monkeypatch.delenv(name, raising=False)
        else:
            monkeypatch.setenv(name, value)
    if not refused:
        viewer.check_spawn()
        return
    with pytest.raises(ConfigError) as caught:
        viewer.check_spawn()
    assert str(caught.value) == (
        "--spawn: no display to open the native rerun viewer on (DISPLAY and WAYLAND_DISPLAY are unset); "
        "save the recording with --rrd FILE or serve it to a browser with --serve"
    )


@pytest.mark.slow
def test_spawn_runs_the_binary_found_without_rerun_on_path(tmp_path, monkeypatch):
    log, fake = tmp_path / "viewer.log", tmp_path / "viewer"
    real = Path(importlib.util.find_spec("rerun_cli").origin).with_name("rerun")
    fake.write_text(FAKE_VIEWER_SCRIPT.format(log=log, rerun=real))
    fake.chmod(0o755)
    monkeypatch.setattr(viewer, "_rerun_executable", lambda option: str(fake))
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    try:
        stream, server = viewer.open_stream(viewer.ViewerOptions(spawn=True), "spawned")
        assert server is None and stream is not None
        started = [line.split() for line in log.read_text().splitlines() if "--version" not in line]
        assert len(started) == 1 and any(a.startswith("--port=") for a in started[0])
        stream.disconnect()
    finally:
        for line in log.read_text().splitlines() if log.exists() else []:
            pid = int(line.split()[0])
            if not gone(pid):  # the stand-in, which became the server
                psutil.Process(pid).kill()


# --- strict JSON -------------------------------------------------------------------------------------------------

SHORT_FOLLOW = ["--plant", "analytic", "--path", "straight", "--set", "follow.path_length_m=0.3"]
# one parameter fitted, and one the gait does not depend on (the motion capture's noise): unidentified
TINY_FIT = ONE_PARAMETER.replace(
    "[experiments.square]", '[free."mocap.noise_m"]\nlow = 0.0\nhigh = 0.01\nstart = 0.002\n[experiments.square]'
)
FAR_PATH = "x,y\n0,0\n1e300,0\n"

COMMANDS = [  # (command line, its exit code): every JSON file it writes must be strict
    (["gait", "--json", "gait.json"], 0),
    (["follow", *SHORT_FOLLOW, "--json", "follow.json"], 0),
    (["follow", "--plant", "analytic", "--path", "far.csv", "--json", "far.json"], 2),  # was Infinity m to go
    (["compare", "--cycles", "1", "--json", "compare.json"], 0),
    (["motor", "--json", "motor.json", "--out", "motor"], 0),
    (["calibrate", "targets.toml", "--out", "cal", "--workers", "1"], 0),
    (["sweep", "sweep.toml", "--out", "sweep"], 0),  # its manifest.json
]
SWEEP = 'command = "gait"\n[base]\n"gait.cycles" = 1\n[axes]\n"hydro.C_D" = [1.0, 2.0]\n'


@pytest.mark.slow
@pytest.mark.parametrize(
    "argv, code", COMMANDS, ids=["gait", "follow", "follow-far", "compare", "motor", "calibrate", "sweep"]
)
def test_every_json_a_command_writes_is_strict(argv, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "targets.toml").write_text(TINY_FIT)
    (tmp_path / "far.csv").write_text(FAR_PATH)
    (tmp_path / "sweep.toml").write_text(SWEEP)
    assert cli.main(argv) == code
    written = sorted(tmp_path.rglob("*.json")) + sorted(tmp_path.rglob(".purcell-twin-manifest.json"))
    assert bool(written) == (code == 0)
    for file in written:
        strict_json(file.read_text())


@pytest.mark.slow
def test_an_unidentified_parameter_has_a_null_sd_and_says_why(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "targets.toml").write_text(TINY_FIT)
    assert cli.main(["calibrate", "targets.toml", "--out", "cal", "--workers", "1"]) == 0
    free = {f["path"]: f for f in strict_json((tmp_path / "cal" / "calibration.json").read_text())["free"]}
    assert free["mocap.noise_m"]["sd"] is None
    assert free["mocap.noise_m"]["sd_reason"] == "unidentified: the targets do not depend on it"
    assert free["hydro.C_D"]["sd"] > 0 and free["hydro.C_D"]["sd_reason"] is None


# --- input files ---------------------------------------------------------------------------------------------


def feed_fifo(fifo: Path, data: bytes, timeout_s: float = 10.0) -> None:
    """Write ``data`` into the named pipe once a reader has opened it (none within the timeout: give up)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
        except OSError:  # ENXIO: no reader yet
            time.sleep(0.01)
            continue
        os.set_blocking(fd, True)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
        except BrokenPipeError:
            pass  # the reader stopped early: its error is what the test sees
        return


def _missing(tmp_path):
    return tmp_path / "nowhere.toml"


def _folder(tmp_path):
    (tmp_path / "folder").mkdir()
    return tmp_path / "folder"


def _fifo(tmp_path):
    os.mkfifo(tmp_path / "pipe.toml")
    threading.Thread(target=feed_fifo, args=(tmp_path / "pipe.toml", b"[hydro]\nC_D = 1.7\n"), daemon=True).start()
    return tmp_path / "pipe.toml"


def _dev_zero(tmp_path):
    return Path("/dev/zero")


def _large(tmp_path):
    with open(tmp_path / "large.toml", "wb") as fh:
        fh.truncate(input_files.MAX_INPUT_BYTES + 1)  # sparse: no disk used
    return tmp_path / "large.toml"


def _not_utf8(tmp_path):
    (tmp_path / "latin1.toml").write_bytes("# réglage\n[hydro]\nC_D = 1.7\n".encode("latin-1"))
    return tmp_path / "latin1.toml"


INPUTS = [  # (what --params names, the one line or the setting printed)
    (_missing, "--params {path}: no such file"),
    (_folder, "--params {path}: is a folder; give a .toml or .json file"),
    (_fifo, "C_D = 1.7"),
    (_dev_zero, "--params {path}: larger than 16 MiB; give a .toml or .json file"),
    (_large, "--params {path}: larger than 16 MiB; give a .toml or .json file"),
    (_not_utf8, "--params {path}: not UTF-8 text (byte 3 is 0xe9); give a .toml or .json file"),
]


@pytest.mark.parametrize("make, expected", INPUTS, ids=lambda v: v.__name__[1:] if callable(v) else None)
def test_params_reads_pipes_and_devices_within_a_bound(make, expected, tmp_path, capsys):
    path = make(tmp_path)
    code = cli.main(["params", "--params", str(path)])
    if expected.startswith("--params"):
        assert code == 2
        assert error_line(capsys) == f"purcell-twin: error: {expected.format(path=path)}"
    else:
        assert code == 0 and expected in capsys.readouterr().out.splitlines()


# --- waypoints -------------------------------------------------------------------------------------------------

BOUND = "valid |x|, |y| <= 1000 m"
FAR_WAYPOINTS = [  # (the file's name and text, or None for --set; the one line)
    (("far.csv", FAR_PATH), f"path file far.csv: waypoint 1 (1e+300, 0) m is out of range: {BOUND}"),
    (
        ("far.toml", "points = [[0, 0], [0.5, 0], [0.5, -1000.5]]"),
        f"waypoint 2 (0.5, -1000.5) m is out of range: {BOUND}",
    ),
    ((None, "[[0, 0], [-1e300, 1]]"), f"follow.waypoints: waypoint 1 (-1e+300, 1) m is out of range: {BOUND}"),
]


@pytest.mark.parametrize("given, message", FAR_WAYPOINTS, ids=["csv", "toml", "set"])
def test_waypoints_beyond_the_bound_are_refused(given, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    name, text = given
    if name is None:
        argv = ["follow", "--plant", "analytic", "--set", "follow.path=waypoints", "--set", f"follow.waypoints={text}"]
    else:
        (tmp_path / name).write_text(text)
        argv = ["follow", "--plant", "analytic", "--path", name]
    assert cli.main(argv) == 2
    line = error_line(capsys)
    assert line.startswith("purcell-twin: error: ") and line.endswith(message)


def test_waypoints_at_the_bound_are_accepted():
    far = waypoints.MAX_WAYPOINT_M
    assert waypoints.check_points([[-far, far], [far, -far]]).tolist() == [[-far, far], [far, -far]]
