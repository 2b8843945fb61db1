"""rerun recordings read back, run outputs, an interrupted run, and where the web viewer listens."""

from __future__ import annotations

import json

import numpy as np
import psutil
import pytest
from fake_viewer import SCRIPT as FAKE_VIEWER_SCRIPT
from rerun.chunk import RrdReader

from purcell_twin import cli
from purcell_twin.output import outputs
from purcell_twin.output.viewer import ViewerOptions, WebViewerServer, open_stream
from twin.twin_plant import TwinPlant

SHORT = ["--path", "straight", "--set", "follow.path_length_m=0.3"]
ENTITIES = [
    "/world/swimmer/central_link",
    "/world/swimmer/float",
    "/world/swimmer/rear_link",
    "/world/swimmer/front_link",
    "/world/trajectory",
    "/world/path",
    "/world/events",
    "/plots/error/e",
    "/plots/error/estimated",
    "/plots/joints/rear/reference",
    "/plots/joints/front/measured",
    "/plots/motors/rear/voltage",
    "/plots/motors/front/current",
    "/log/events",
]


def rows_by_entity(path) -> tuple[dict, dict]:
    """Temporal and static row counts per entity path of an .rrd file."""
    temporal, static = {}, {}
    for chunk in RrdReader(str(path)).stream():
        target = static if chunk.is_static else temporal
        target[str(chunk.entity_path)] = target.get(str(chunk.entity_path), 0) + chunk.num_rows
    return temporal, static


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("recorded")
    code = cli.main(["follow", *SHORT, "--rrd", str(base / "run.rrd"), "--out", str(base / "out")])
    assert code == 0
    return base


@pytest.mark.slow
def test_recording_has_the_entity_layout_and_counts(recorded_run):
    temporal, static = rows_by_entity(recorded_run / "run.rrd")
    for entity in ENTITIES:
        assert entity in temporal or entity in static, entity
    assert any(e.startswith("/world/swimmer/float/") for e in static)  # the MJCF's own geometry
    series = np.load(recorded_run / "out" / "series.npz")
    summary = json.loads((recorded_run / "out" / "summary.json").read_text())
    assert temporal["/world/trajectory"] == len(series["t"])
    assert temporal["/world/swimmer/central_link"] == len(series["t"])
    assert temporal["/log/events"] == temporal["/world/events"] == len(summary["events"])
    assert temporal["/plots/error/estimated"] == len(series["estimate_t"]) > 0  # the follower's belief
    reader = RrdReader(str(recorded_run / "run.rrd"))
    assert [r.application_id for r in reader.recordings()] == ["purcell-twin"]
    assert reader.blueprints()  # the default layout travels with the recording


@pytest.mark.slow
def test_run_outputs_are_written_and_round_trip(recorded_run):
    """The figures are PNGs; the parameter file reloads to the parameters of the run (the defaults with the
    options given); the series are the run's, checked here against each other and against the summary: the
    cross-track error of every true pose to the straight 0.3 m path (its end included), recomputed here, and
    its MSE; the events and the belief at every primitive's end; the motion capture at 10 Hz, the true pose
    plus the configured noise (2 mm, 0.01 rad): its mean within 3 standard errors of zero, its standard
    deviation within 20 % of the configured one (141 samples: 3.4 standard errors of a standard deviation;
    measured -2.4 %, -1.2 % and -2.0 %)."""
    from purcell_twin.settings import config

    out = recorded_run / "out"
    for name in ("trajectory.png", "error.png", "joints.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    series = np.load(out / "series.npz")
    summary = json.loads((out / "summary.json").read_text())
    assert {
        *("t", "pose", "alpha", "alpha_ref", "voltage", "mocap_t", "mocap_pose", "event_t", "error_m"),
        *("error_cycle_mean_m", "estimate_t", "estimate_pose", "estimate_error_m"),
    } <= set(series)
    given = config.load(dotted={"follow.path": "straight", "follow.path_length_m": 0.3})
    assert config.load(files=[out / "params.toml"]) == given
    assert summary["params"] == config.to_dict(given)

    t, pose = series["t"], series["pose"]
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(summary["sim_time_s"])
    x, y = pose[:, 0], pose[:, 1]
    error = np.sign(y) * np.hypot(y, np.clip(x - 0.3, 0.0, None) + np.clip(-x, 0.0, None))
    np.testing.assert_allclose(series["error_m"], error, rtol=0, atol=1e-12)
    assert summary["mse_m2"] == pytest.approx(np.mean(error**2), rel=1e-12)
    np.testing.assert_array_equal(series["event_t"], [e["t_s"] for e in summary["events"]])
    assert list(series["event_kind"]) == [e["kind"] for e in summary["events"]]
    period = summary["params"]["follow"]["period_s"]
    np.testing.assert_allclose(series["estimate_t"], series["primitive_start_t"] + period, atol=1e-9)
    assert len(series["estimate_t"]) == summary["n_translation_primitives"] + summary["n_rotation_primitives"]

    captured = series["mocap_t"]
    np.testing.assert_allclose(np.diff(captured), 0.1, atol=1e-9)
    truth = np.c_[[np.interp(captured, t, pose[:, k]) for k in range(3)]].T
    noise, sigma = series["mocap_pose"] - truth, np.array([0.002, 0.002, 0.01])
    assert np.all(np.abs(noise.mean(axis=0)) < 3 * sigma / np.sqrt(len(captured)))
    np.testing.assert_allclose(noise.std(axis=0), sigma, rtol=0.2)


def test_npz_round_trip(tmp_path):
    from purcell_twin.settings import config

    arrays = {"t": np.linspace(0, 1, 5), "pose": np.arange(15.0).reshape(5, 3), "kind": np.array(["a", "bb"])}
    outputs.prepare(tmp_path / "run", False, ["test"]).write_run(config.load(), {"x": 1}, arrays)
    back = np.load(tmp_path / "run" / "series.npz")
    for key, value in arrays.items():
        np.testing.assert_array_equal(back[key], value)
    assert config.load(files=[tmp_path / "run" / "params.toml"]) == config.load()


@pytest.mark.slow
@pytest.mark.parametrize("failure, code, status", [("interrupt", 130, "interrupted"), ("diverge", 3, "diverged")])
def test_an_interrupted_or_diverged_run_leaves_valid_files(tmp_path, monkeypatch, capsys, failure, code, status):
    """Ctrl-C, or a state that blows up, in the middle of a primitive: the exit code says which, and the
    summary, series and recording hold the run up to then."""
    original, calls = TwinPlant._compiled_periods, {"n": 0}

    def fail_later(self, k0, m, every, row):  # a batch of m control periods of the compiled loop
        if calls["n"] < 4000 <= calls["n"] + m:  # after characterisation (3200 periods), inside the run
            if failure == "interrupt":
                raise KeyboardInterrupt
            self.data.qvel[0] = np.nan
        calls["n"] += m
        return original(self, k0, m, every, row)

    monkeypatch.setattr(TwinPlant, "_compiled_periods", fail_later)
    result = cli.main(["follow", *SHORT, "--rrd", str(tmp_path / "run.rrd"), "--out", str(tmp_path / "out")])
    assert result == code
    assert status in capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"].startswith(status) and not summary["reached_end"]
    series = np.load(tmp_path / "out" / "series.npz")
    assert 0 < series["t"][-1] < 20
    temporal, _ = rows_by_entity(tmp_path / "run.rrd")
    assert temporal["/world/trajectory"] == len(series["t"])


def test_headless_without_viewing_options():
    assert open_stream(ViewerOptions(), "x") == (None, None)


def test_web_viewer_listens_on_this_machine_only():
    with WebViewerServer() as server:
        root = psutil.Process(server.process.pid)
        listening = {
            (c.laddr.ip, c.laddr.port)
            for p in [root, *root.children(recursive=True)]
            for c in p.net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN
        }
        assert {port for _, port in listening} >= {server.grpc_port, server.web_port}
        assert {ip for ip, _ in listening} == {"127.0.0.1"}
        assert server.url.startswith("http://127.0.0.1:")
    assert server.process.poll() is not None


@pytest.mark.slow
def test_a_normal_run_prints_one_line_and_no_progress_bar_off_a_terminal(capsys):
    """The result line goes to stdout, unless stdout carries the JSON summary; then to stderr."""
    assert cli.main(["follow", "--plant", "analytic", *SHORT]) == 0
    out, err = capsys.readouterr()
    assert err == "" and len(out.strip().splitlines()) == 1 and "reached the end" in out
    assert cli.main(["follow", "--plant", "analytic", *SHORT, "--json", "-"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["reached_end"] and len(err.strip().splitlines()) == 1 and "reached the end" in err


def test_an_interrupted_gait_keeps_its_whole_cycles(tmp_path, monkeypatch):
    from twin.analytic import AnalyticModel

    original, calls = AnalyticModel.integrate, {"n": 0}

    def interrupt_third_cycle(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(AnalyticModel, "integrate", interrupt_third_cycle)
    out = tmp_path / "gait"
    assert cli.main(["gait", "--cycles", "10", "--out", str(out)]) == 130
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and len(summary["per_cycle"]) == 2
    series = np.load(out / "series.npz")
    assert series["t"][-1] == pytest.approx(2 * 4.0)


@pytest.mark.slow
def test_every_run_gets_a_recording_of_its_own(tmp_path):
    """Two runs of the same command: distinct recording ids, so that opened together they do not merge."""
    ids = []
    for k in range(2):
        assert cli.main(["follow", "--plant", "analytic", *SHORT, "--rrd", str(tmp_path / f"r{k}.rrd")]) == 0
        ids += [r.recording_id for r in RrdReader(str(tmp_path / f"r{k}.rrd")).recordings()]
    assert len(ids) == 2 and ids[0] != ids[1] and all(i.startswith("follow-straight-") for i in ids)


@pytest.mark.slow
def test_spawn_starts_the_native_viewer_and_streams_to_it(tmp_path, monkeypatch):
    from purcell_twin.output import viewer

    log = tmp_path / "viewer.log"
    fake = tmp_path / "bin" / "rerun"
    fake.parent.mkdir()
    fake.write_text(FAKE_VIEWER_SCRIPT.format(log=log, rerun=viewer._rerun_executable("--spawn")))
    fake.chmod(0o755)
    monkeypatch.setattr(viewer, "_rerun_executable", lambda option: str(fake))
    monkeypatch.setenv("DISPLAY", ":0")  # the stand-in opens no window
    try:
        assert cli.main(["follow", "--plant", "analytic", *SHORT, "--spawn", "--out", str(tmp_path / "out")]) == 0
        started = [line.split() for line in log.read_text().splitlines() if "--version" not in line]
        assert len(started) == 1 and any(a.startswith("--port=") for a in started[0])
        assert json.loads((tmp_path / "out" / "summary.json").read_text())["reached_end"]
    finally:
        for line in log.read_text().splitlines() if log.exists() else []:
            pid = int(line.split()[0])
            if psutil.pid_exists(pid):  # the viewer stand-in and the server it started
                viewer = psutil.Process(pid)
                for p in [*viewer.children(recursive=True), viewer]:
                    p.kill()
