"""Parameter resolution: presets, TOML files, dotted overrides, and every rejection path."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from purcell_twin import cli
from purcell_twin.settings import config
from purcell_twin.settings.params import Params
from twin.errors import ConfigError


def test_defaults_are_the_prototype_preset():
    assert config.load() == config.load("prototype")
    assert "symmetric" in config.preset_names() and "kelasidi" in config.preset_names()


def test_resolved_toml_round_trips(tmp_path):
    params = config.load("kelasidi", dotted={"hydro.C_D": 1.3, "gait.corners": [[0.1, 0.2], [0.3, -0.1], [-0.2, 0.0]]})
    path = tmp_path / "resolved.toml"
    path.write_text(config.dumps(params))
    assert config.load(files=[path]) == params


def test_dotted_access_and_overrides():
    params = config.load(dotted={"hydro.C_D": 1.2, "hydro.front.mu_n": 0.05})
    assert config.get(params, "hydro.C_D") == 1.2
    assert config.get(params, "hydro.front.mu_n") == 0.05
    assert config.get(params, "hydro.rear.mu_n") is None


PROVENANCES = {"paper", "datasheet", "derived", "standard", "estimate", "option", "derived unless given"}


def leaves(obj, prefix=""):
    """(dotted path, metadata, default) of every setting."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from leaves(value, f"{prefix}{f.name}.")
        else:
            yield prefix + f.name, f.metadata, value


def test_every_field_has_unit_provenance_doc_and_a_default_inside_its_range():
    """Each setting names its unit ('-' when it has none), one of the provenances the module docstring
    lists, a meaning in words, and a default that its own validation accepts."""
    found = list(leaves(Params()))
    assert len(found) > 60
    for path, meta, default in found:
        assert meta["unit"], path
        assert meta["prov"] in PROVENANCES, (path, meta["prov"])
        assert len(meta["doc"].split()) >= 2, (path, meta["doc"])
        if meta["kind"] in ("num", "int") and default is not None:
            assert config.get(config.load(dotted={path: default}), path) == default, path
    table = config.describe(Params()).splitlines()
    assert len(table) == len(found)


REJECTIONS = [
    ({"hydro.CD": 1.0}, "unknown key 'hydro.CD'"),
    ({"geometry.front_length_m": -0.1}, "geometry.front_length_m = -0.1 is out of range"),
    ({"geometry.joint_limit_rad": 2.0}, "geometry.joint_limit_rad = 2.0 is out of range: valid [0.05, 1.5708]"),
    ({"hydro.C_D": "big"}, "hydro.C_D = 'big': expected a number"),
    ({"hydro.linear_drag": 1}, "hydro.linear_drag = 1: expected true or false"),
    ({"gait.cycles": 2.5}, "gait.cycles = 2.5: expected an integer"),
    ({"hydro.model": "cfd"}, "hydro.model = 'cfd': valid choices are morison, native_complete, native"),
    ({"sim.timestep_s": 0.003}, "sim.timestep_s = 0.003 s must divide the PD period"),
    ({"gait.kind": "polygon", "gait.corners": [[0.1, 0.2]]}, "gait.corners: a polygon gait needs at least 3"),
    (
        {"gait.kind": "polygon", "gait.corners": [[0.1, 0.2], [2.0, 0.0], [0, 1]]},
        "gait.corners: the gait reaches |alpha| = 2 rad, beyond the joint range",
    ),
    ({"gait.corners": "0.1,0.2"}, "gait.corners = '0.1,0.2': expected a list of [alpha1, alpha2] pairs"),
    (
        {"gait.kind": "fourier", "gait.fourier": [[False, False], [True, False], [False, True]]},
        "gait.fourier = [[False, False], [True, False], [False, True]]: expected a list of [alpha1, alpha2] pairs",
    ),
    ({"gait.corners": [["1", "0"], [0, 1], [-1, 0]]}, "gait.corners = [['1', '0'], [0, 1], [-1, 0]]: expected a list"),
    ({"geometry.joint_limit_rad": 0.5}, "gait.amplitude_rad: the gait reaches |alpha| = 0.7854 rad"),
    ({"fluid.current_x_mps": float("nan")}, "fluid.current_x_mps = nan is out of range"),
    ({"hydro.C_D.x": 1}, "hydro.C_D is a setting, not a table"),
    ({"hydro": 3}, "hydro must be a table of settings"),
    (
        {"follow.path": "zigzag"},
        "follow.path = 'zigzag': valid are straight, inclined, combined, waypoints (follow.waypoints), or a .csv/.toml",
    ),
    ({"follow.amplitude_rad": 1.56}, "follow.amplitude_rad = 1.56 rad is beyond the joint range +-1.5358 rad"),
    ({"follow.eval_every": 0}, "follow.eval_every = 0 is out of range: valid [1, 1000]"),
    (
        {  # the loop itself peaks at 1.381 rad; pulled onto the anchor, at 1.595
            "follow.turn_left_fourier": [
                [-0.271, 0.243],
                [0.533, -0.448],
                [0.438, -0.529],
                [-0.143, -0.084],
                [-0.013, 0.572],
                [0.331, -0.229],
                [-0.276, 0.436],
            ]
        },
        "follow.turn_left_fourier: the loop, entered at the steering anchor (-follow.amplitude_rad, 0), reaches",
    ),
    (
        {"follow.steer_period_s": 1.003},
        "follow.steer_period_s = 1.003 s is not a whole number of the twin's control periods (1/pd.rate_hz = 0.005 s)",
    ),
    ({"follow.period_s": 2.0001}, "follow.period_s = 2.0001 s is not a whole number of the twin's control periods"),
    ({"mocap.loss": 1.0}, "mocap.loss = 1.0 is out of range: valid [0, 0.95]"),
    ({"geometry.rear_joint_zero_rad": 0.5}, "geometry.rear_joint_zero_rad = 0.5 is out of range: valid [-0.2, 0.2]"),
]


@pytest.mark.parametrize("dotted, message", REJECTIONS)
def test_rejections_name_the_field_and_range(dotted, message):
    with pytest.raises(ConfigError) as info:
        config.load(dotted=dotted)
    text = str(info.value)
    assert message in text
    assert "\n" not in text


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        config.load(files=[tmp_path / "missing.toml"])
    bad = tmp_path / "bad.toml"
    bad.write_text("[hydro\nC_D = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        config.load(files=[bad])
    with pytest.raises(ConfigError, match="unknown preset 'pool'"):
        config.load("pool")


@pytest.mark.slow
def test_cli_reports_one_line_without_traceback():
    out = subprocess.run(
        [sys.executable, "-m", "purcell_twin.cli", "gait", "--set", "hydro.C_D=-1"], capture_output=True, text=True
    )
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == ["purcell-twin: error: hydro.C_D = -1.0 is out of range: valid [0, 5]"]
    assert "Traceback" not in out.stderr


def test_cli_params_prints_loadable_toml(tmp_path, capsys):
    assert cli.main(["params", "--preset", "symmetric", "--set", "gait.period_s=3"]) == 0
    path = tmp_path / "p.toml"
    path.write_text(capsys.readouterr().out)
    assert config.load(files=[path]) == config.load("symmetric", dotted={"gait.period_s": 3.0})
