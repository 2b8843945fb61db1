"""The compiled control loop degrades (issue #21): where MuJoCo's C functions cannot be called from numba
(the library not found or not loadable, a function it does not export, the bindings without the private
``_address``), a plant asking for ``sim.loop = compiled`` runs the Python loop, with the same trajectory
to the last bit and one warning line on stderr per process; where they can (here, and in CI), the probe
passes and the plant keeps the compiled loop."""

from __future__ import annotations

import json
import threading

import mujoco
import numpy as np
import pytest

from purcell_twin import cli
from purcell_twin.settings import config
from twin import mujoco_c

SERIES = ("t", "pose", "velocity", "alpha", "alpha_ref")
EXTRA = ("voltage", "current")


@pytest.fixture
def probe_anew(monkeypatch):
    """The probe run anew in this test (it is cached per process), and anew after it, once the test's
    monkeypatches are undone (this fixture's teardown runs before monkeypatch's)."""
    mujoco_c.probe.cache_clear()
    yield monkeypatch
    mujoco_c.probe.cache_clear()


def break_library_lookup(monkeypatch):
    monkeypatch.setattr(mujoco_c, "library_path", lambda: "/nonexistent/libmujoco.so.0")


def break_pointer_attribute(monkeypatch):
    monkeypatch.delattr(mujoco.MjModel, "_address")


def break_required_symbol(monkeypatch):
    monkeypatch.setattr(mujoco_c, "REQUIRED", (*mujoco_c.REQUIRED, "mj_no_such_function"))


def break_library_version(monkeypatch):
    monkeypatch.setattr(mujoco, "mj_version", lambda: 0)


def break_compiled_call(monkeypatch):
    from numba.core.errors import TypingError

    def fails(*_):
        raise TypingError("Failed in nopython mode pipeline (step: nopython frontend)\nmore lines")

    monkeypatch.setattr(mujoco_c, "steps", fails)


FAILURES = {
    "library": (break_library_lookup, "cannot load /nonexistent/libmujoco.so.0: cannot open shared object"),
    "pointer": (break_pointer_attribute, "MjModel has no _address"),
    "symbol": (break_required_symbol, "does not export mj_no_such_function"),
    "version": (break_library_version, f"is MuJoCo {mujoco.mj_version()}, the bindings 0"),
    "compile": (break_compiled_call, "numba cannot compile a call of libmujoco"),
}


def warnings_in(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("purcell-twin: warning: the compiled control loop")]


def gait_run(params):
    from controllers.gaits import gait_from_params
    from twin.twin_plant import TwinPlant

    plant = TwinPlant(params)
    return plant, plant.run_gait(gait_from_params(params), 1)


def assert_same_record(a, b) -> None:
    for series in SERIES:
        np.testing.assert_array_equal(getattr(a, series), getattr(b, series), err_msg=series)
    for series in EXTRA:
        np.testing.assert_array_equal(a.extra[series], b.extra[series], err_msg=series)


@pytest.fixture(scope="module")
def python_loop_run():
    """One cycle of the default gait on the Python loop (which never probes)."""
    _, traj = gait_run(config.load(dotted={"sim.loop": "python"}))
    return traj


@pytest.mark.slow
@pytest.mark.parametrize("failure", sorted(FAILURES))
def test_a_failed_probe_runs_the_python_loop_with_one_warning(failure, probe_anew, capsys, python_loop_run):
    """Two plants asking for the compiled loop where the probe fails: both run the Python loop (the
    record equal to sim.loop = python's to the last bit), and stderr holds one warning that says why."""
    breaks, reason = FAILURES[failure]
    breaks(probe_anew)
    params = config.load()
    assert params.sim.loop == "compiled"
    runs = [gait_run(params) for _ in range(2)]
    err = capsys.readouterr().err
    for plant, traj in runs:
        assert plant.loop == "python"
        assert plant.params.sim.loop == "compiled"  # the parameters asked for stay as asked
        assert_same_record(traj, python_loop_run)
    (line,) = warnings_in(err)
    assert reason in line
    assert line.endswith(f"running the Python loop (sim.loop = python), about {mujoco_c.SLOWDOWN}x slower")
    assert mujoco_c.probe() is not None and not mujoco_c.available()
    assert warnings_in(capsys.readouterr().err) == []  # cached: no second warning


@pytest.mark.slow
def test_a_gait_command_where_the_probe_fails_gives_the_python_loops_summary(probe_anew, capfd, tmp_path):
    """``purcell-twin gait --plant twin`` with the symbol check failing: the run completes, its summary is
    the Python loop's but for the wall time and the sim.loop asked for, and one warning is on stderr."""
    summaries = {}
    for loop in ("python", "compiled"):
        if loop == "compiled":
            break_required_symbol(probe_anew)
        path = tmp_path / f"{loop}.json"
        argv = ["gait", "--plant", "twin", "--cycles", "1", "--set", f"sim.loop={loop}", "--json", str(path)]
        assert cli.main(argv) == 0
        summary = json.loads(path.read_text())
        assert summary["status"] == "completed" and summary["params"]["sim"]["loop"] == loop
        del summary["wall_time_s"], summary["params"]["sim"]["loop"]
        summaries[loop] = summary
    assert summaries["compiled"] == summaries["python"]
    (line,) = warnings_in(capfd.readouterr().err)
    assert "mj_no_such_function" in line


def test_plants_built_in_threads_at_once_warn_once(probe_anew, capsys):
    break_pointer_attribute(probe_anew)
    results: list[bool] = []
    threads = [threading.Thread(target=lambda: results.append(mujoco_c.available())) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert results == [False] * 8
    assert len(warnings_in(capsys.readouterr().err)) == 1


def test_the_probe_passes_here_and_plants_keep_the_compiled_loop(probe_anew, capsys):
    """On this machine (and in CI) MuJoCo's C functions can be called from numba: no warning, and a plant
    asking for the compiled loop runs it (so the test of compiled against python loops compares two)."""
    from twin.twin_plant import TwinPlant

    assert mujoco_c.probe() is None and mujoco_c.available()
    plant = TwinPlant(config.load())
    assert plant.loop == "compiled"
    assert plant._periods[1][:2] == (plant.model._address, plant.data._address)
    assert TwinPlant(config.load(dotted={"sim.loop": "python"})).loop == "python"
    assert warnings_in(capsys.readouterr().err) == []


def test_the_library_is_the_one_the_bindings_link(monkeypatch, tmp_path):
    """The file mapped into the process (Linux), which is the one the wheel ships beside the bindings;
    without either, the lookup says where it looked."""
    from pathlib import Path

    found = Path(mujoco_c.library_path())
    assert found.name.startswith("libmujoco") and found.is_file()
    assert found.resolve().parent == Path(mujoco.__file__).resolve().parent
    monkeypatch.setattr(mujoco_c, "MAPS", str(tmp_path / "no-maps"))
    assert Path(mujoco_c.library_path()).resolve() == found.resolve()  # the package's folder
    monkeypatch.setattr(mujoco, "__file__", str(tmp_path / "__init__.py"))
    with pytest.raises(mujoco_c.Unavailable, match="no MuJoCo shared library"):
        mujoco_c.library_path()
