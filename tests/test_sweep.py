"""purcell-twin sweep: designs, the Parquet table, resuming, failed runs, Ctrl-C, a dask cluster, bad files."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from purcell_twin import cli
from purcell_twin.sweep import execution as sweep
from purcell_twin.sweep.spec import load_sweep

GRID = """command = "gait"
[base]
"gait.plant" = "analytic"
"gait.cycles" = 1
[axes]
"gait.amplitude_rad" = [0.6, 0.8]
"hydro.C_D" = [1.0, 2.0]
"""


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def rows(folder: Path) -> list[dict]:
    return pq.read_table(folder / sweep.TABLE).to_pylist()


def one_cycle_dx(amplitude_rad: float, c_d: float) -> float:
    """World-x displacement of one cycle of the default gait at this amplitude and normal drag coefficient,
    run here on the analytic plant (not through the sweep or the gait command)."""
    from controllers.gaits import gait_from_params
    from purcell_twin.settings import config
    from twin.plant import AnalyticPlant

    params = config.load(dotted={"gait.amplitude_rad": amplitude_rad, "hydro.C_D": c_d})
    gait, plant = gait_from_params(params), AnalyticPlant(params)
    plant.reset(shape=gait.start)
    start = plant.pose()
    plant.set_reference(gait)
    plant.advance(gait.period_s)
    return float(plant.pose()[0] - start[0])


def test_a_grid_sweep_writes_a_row_per_run_and_a_rerun_skips_them(tmp_path, capsys):
    """A row per point of the grid, each with its own run's metrics: its displacement is that of its
    amplitude and C_D, run here on its own (to 1e-6 m; the four differ by 0.45 mm and more). More normal drag,
    more distance per gait at either amplitude (measured 7.8 against 13.1 mm at 0.6 rad, 13.5 against 23.4 mm
    at 0.8 rad): the swimmer's thrust is its links' drag across them, which C_D scales, while the tangential
    skin friction that resists it is C_f's. A rerun skips every finished run and leaves the table as it was."""
    spec = write(tmp_path, GRID)
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "2"]) == 0
    table = rows(tmp_path / "out")
    assert len(table) == 4 and {r["status"] for r in table} == {"completed"}
    points = {(r["param.gait.amplitude_rad"], r["param.hydro.C_D"]) for r in table}
    assert points == {(0.6, 1.0), (0.6, 2.0), (0.8, 1.0), (0.8, 2.0)}
    assert all(r["wall_time_s"] > 0 for r in table)
    by = {(r["param.gait.amplitude_rad"], r["param.hydro.C_D"]): abs(r["total.dx_m"]) for r in table}
    for r in table:
        point = (r["param.gait.amplitude_rad"], r["param.hydro.C_D"])
        assert r["total.dx_m"] == pytest.approx(one_cycle_dx(*point), abs=1e-6), point
    for amplitude in (0.6, 0.8):
        assert by[(amplitude, 2.0)] > by[(amplitude, 1.0)]
    before = (tmp_path / "out" / sweep.TABLE).read_bytes()
    capsys.readouterr()
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 0
    assert "4 finished before" in capsys.readouterr().out
    assert rows(tmp_path / "out") == pq.read_table(pa.BufferReader(before)).to_pylist()


def test_the_tables_rows_are_in_the_sweeps_order_whatever_order_its_runs_finish_in(tmp_path, monkeypatch):
    """The grid's runs delivered first to last, then last to first: both tables list them in the sweep's order
    (amplitude, then C_D, as the grid spans them), with the same columns and, but for the wall time, the same
    values."""
    real = sweep.run_pool

    def delivered(order):
        def pool(jobs, workers, on_result, stop=None):
            finished = {}
            real(jobs, workers, on_result=lambda key, row: finished.__setitem__(key, row), stop=stop)
            for key in order(list(jobs)):
                on_result(key, finished[key])

        return pool

    spec = write(tmp_path, GRID)
    tables = []
    for name, order in (("forward", list), ("backward", lambda keys: keys[::-1])):
        monkeypatch.setattr(sweep, "run_pool", delivered(order))
        assert cli.main(["sweep", str(spec), "--out", str(tmp_path / name)]) == 0
        tables.append([{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows(tmp_path / name)])
    assert tables[0] == tables[1]
    grid = [(r["param.gait.amplitude_rad"], r["param.hydro.C_D"]) for r in tables[0]]
    assert grid == [(0.6, 1.0), (0.6, 2.0), (0.8, 1.0), (0.8, 2.0)]


@pytest.mark.parametrize("kind", ["random", "lhs"])
def test_sampled_designs_are_seeded_and_stay_in_their_ranges(tmp_path, kind):
    text = f"""command = "follow"
repetitions = 2
[design]
kind = "{kind}"
samples = 8
seed = 3
[axes]
"follow.threshold_m" = {{low = 0.05, high = 0.25}}
"follow.eval_every" = {{low = 2, high = 6}}
"""
    a, b = load_sweep(write(tmp_path, text)).runs(), load_sweep(write(tmp_path, text, "b.toml")).runs()
    assert [r.dotted for r in a] == [r.dotted for r in b] and len(a) == 16  # 8 points x 2 seeds
    assert sorted({r.dotted["mocap.seed"] for r in a}) == [0, 1]
    thresholds = np.array([r.dotted["follow.threshold_m"] for r in a[::2]])
    assert np.all((thresholds >= 0.05) & (thresholds <= 0.25))
    assert all(isinstance(r.dotted["follow.eval_every"], int) for r in a)
    if kind == "lhs":  # one sample in each eighth of the range
        assert sorted(np.floor((thresholds - 0.05) / 0.2 * 8).astype(int)) == list(range(8))


def test_a_failed_run_is_a_row_and_the_sweep_goes_on(tmp_path, monkeypatch):
    real = sweep.evaluate

    def failing(command, params):
        if params.hydro.C_D == 2.0:
            raise RuntimeError("the model broke")
        return real(command, params)

    monkeypatch.setattr(sweep, "evaluate", failing)  # the pool's workers are forked: they see it too
    assert cli.main(["sweep", str(write(tmp_path, GRID)), "--out", str(tmp_path / "out"), "--workers", "2"]) == 0
    table = {r["param.hydro.C_D"]: r for r in rows(tmp_path / "out")}
    assert table[2.0]["status"] == "failed" and table[2.0]["error"] == "RuntimeError: the model broke"
    assert table[1.0]["status"] == "completed" and table[1.0]["error"] is None


@pytest.mark.slow
def test_ctrl_c_leaves_a_valid_table_of_the_finished_runs(tmp_path):
    """Twenty follow runs on two workers, Ctrl-C once some are in the table: exit 130, the table holds only
    finished runs, and a rerun completes the rest."""
    text = """command = "follow"
[base]
"follow.plant" = "analytic"
"follow.path" = "straight"
"follow.path_length_m" = 0.3
[axes]
"follow.threshold_m" = [0.05, 0.06, 0.07, 0.08, 0.09, 0.10, 0.11, 0.12, 0.13, 0.14]
"mocap.seed" = [0, 1]
"""
    spec, out = write(tmp_path, text), tmp_path / "out"
    command = [sys.executable, "-m", "purcell_twin.cli"]
    child = subprocess.Popen(
        [*command, "sweep", str(spec), "--out", str(out), "--workers", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])},
    )
    deadline = time.monotonic() + 60
    while not (out / sweep.TABLE).exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    child.send_signal(signal.SIGINT)
    said, err = child.communicate(timeout=30)
    assert child.returncode == 130, err
    done = rows(out)
    assert 0 < len(done) < 20 and {r["status"] for r in done} == {"completed"}
    assert f"sweep interrupted: {len(done)} of 20 runs in the table" in said.decode()  # all it finished
    assert subprocess.run([*command, "sweep", str(spec), "--out", str(out)], cwd=tmp_path).returncode == 0
    assert len(rows(out)) == 20


@pytest.mark.slow
def test_a_dask_cluster_gives_the_same_table(tmp_path):
    from distributed import LocalCluster

    spec = write(tmp_path, GRID)
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "local")]) == 0
    cluster = {"n_workers": 1, "threads_per_worker": 2, "processes": False, "dashboard_address": None}
    with LocalCluster(host="127.0.0.1", protocol="tcp", scheduler_port=0, **cluster) as c:
        dask = ["--executor", "dask", "--scheduler", c.scheduler_address]
        code = cli.main(["sweep", str(spec), "--out", str(tmp_path / "dask"), *dask])
    assert code == 0

    def metrics(folder):
        return {r["run_id"]: {k: v for k, v in r.items() if k != "wall_time_s"} for r in rows(folder)}

    assert metrics(tmp_path / "dask") == metrics(tmp_path / "local")


BAD = [
    ('command = "swim"\n[axes]\n"hydro.C_D" = [1]\n', "command: 'swim' is not one of gait, follow, compare"),
    ('command = "gait"\n[axes]\n"hydro.nope" = [1]\n', "axes.hydro.nope: unknown parameter 'hydro.nope'"),
    ('command = "gait"\ncolour = 1\n[axes]\n"hydro.C_D" = [1]\n', "colour: unknown entry"),
    ('command = "gait"\n[axes]\n"hydro.C_D" = []\n', "axes.hydro.C_D: a grid axis is a non-empty list"),
    ('command = "gait"\n[axes]\n"hydro.C_D" = [-1.0]\n', "hydro.C_D = -1.0 is out of range"),
    ('command = "gait"\n[design]\nkind = "lhs"\nsamples = 4\n[axes]\n"hydro.C_D" = {low = 1, high = 9}\n', "[1, 9]"),
    ('command = "gait"\n[design]\nseed = 1\n[axes]\n"hydro.C_D" = [1]\n', "design.seed: does not apply to a grid"),
    ('command = "gait"\nrepetitions = 3\n[axes]\n"hydro.C_D" = [1]\n', "repetitions: repeats over mocap seeds"),
    ('command = "gait"\n[axes\n', "not valid TOML"),
    (
        'command = "follow"\nrepetitions = 10000\n[design]\nkind = "random"\nsamples = 100\n[axes]\n'
        '"hydro.C_D" = {low = 1, high = 2}\n',
        "1000000 runs; a sweep holds at most 100000",
    ),
]


@pytest.mark.parametrize("text, message", BAD, ids=[m.split(":")[0][:24] for _, m in BAD])
def test_a_bad_sweep_file_is_one_line_naming_the_entry(tmp_path, capsys, text, message):
    code = cli.main(["sweep", str(write(tmp_path, text)), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0] and "sweep.toml" in err[0], err
    assert not (tmp_path / "out").exists()


def test_another_sweep_in_the_folder_is_refused_and_foreign_files_are_kept(tmp_path, capsys):
    spec = write(tmp_path, GRID)
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 0
    other = write(tmp_path, GRID.replace("0.8]", "0.9]"), "other.toml")
    assert cli.main(["sweep", str(other), "--out", str(tmp_path / "out")]) == 2
    assert "holds another sweep" in capsys.readouterr().err
    (tmp_path / "out" / "notes.txt").write_text("mine")
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2  # resuming: only its own files
    assert cli.main(["sweep", str(other), "--out", str(tmp_path / "out"), "--force"]) == 2
    assert (tmp_path / "out" / "notes.txt").read_text() == "mine"
