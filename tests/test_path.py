"""Path planner: curves split to a tolerance, contiguous segments, scenarios, waypoint files and their errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.path import Path, arc, load_path, point_segment_distance, scenario, simplify
from purcell_twin.settings import config
from twin.errors import ConfigError

finite = st.floats(-10, 10, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    cx=finite,
    cy=finite,
    radius=st.floats(0.05, 5.0),
    start=st.floats(-math.pi, math.pi),
    sweep=st.floats(-2 * math.pi, 2 * math.pi).filter(lambda s: abs(s) > 1e-3),
    tol=st.floats(1e-4, 0.05),
)
def test_every_point_of_an_arc_is_within_tolerance_of_its_segment(cx, cy, radius, start, sweep, tol):
    pts = arc((cx, cy), radius, start, start + sweep, tol)
    n = len(pts) - 1
    u = np.linspace(0, 1, 201)
    for k in range(n):  # the arc between vertices k and k + 1 against chord k
        phi = start + sweep * (k + u) / n
        curve = np.c_[cx + radius * np.cos(phi), cy + radius * np.sin(phi)]
        assert point_segment_distance(curve, pts[k], pts[k + 1]).max() <= tol * (1 + 1e-9) + 1e-12
    np.testing.assert_allclose(pts[0], [cx + radius * math.cos(start), cy + radius * math.sin(start)], atol=1e-12)
    np.testing.assert_allclose(
        pts[-1], [cx + radius * math.cos(start + sweep), cy + radius * math.sin(start + sweep)], atol=1e-12
    )


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(finite, finite), min_size=2, max_size=40), st.floats(1e-3, 1.0))
def test_simplified_samples_stay_within_tolerance_and_segments_are_contiguous(samples, tol):
    pts = np.array(samples)
    index = simplify(pts, tol)
    # contiguous: the kept samples run in order from the first to the last, each segment starting where
    # the previous one ended, so together they cover every sample exactly once
    assert index[0] == 0 and index[-1] == len(pts) - 1 and np.all(np.diff(index) > 0)
    for i, j in zip(index[:-1], index[1:]):
        assert point_segment_distance(pts[i : j + 1], pts[i], pts[j]).max() <= tol + 1e-9


def test_scenarios_have_the_papers_headings_and_length():
    L = 1.5
    straight, inclined, combined = (scenario(n, L) for n in ("straight", "inclined", "combined"))
    assert straight.heading(0) == 0.0 and straight.length(0) == pytest.approx(L)
    assert inclined.heading(0) == pytest.approx(math.pi / 4) and inclined.length(0) == pytest.approx(L)
    assert combined.n_segments == 2
    assert combined.heading(0) == pytest.approx(math.pi / 4) and combined.heading(1) == pytest.approx(0.0)
    assert combined.length(0) + combined.length(1) == pytest.approx(L)


def test_cross_track_is_positive_to_the_left():
    p = Path(np.array([[0.0, 0.0], [1.0, 1.0]]))
    assert p.cross_track(0, [0.0, 1.0]) == pytest.approx(math.sqrt(0.5))
    assert p.cross_track(0, [1.0, 0.0]) == pytest.approx(-math.sqrt(0.5))
    assert p.along(0, [1.0, 1.0]) == pytest.approx(math.sqrt(2))


def resolved_path(spec: str) -> Path:
    """The path a user's ``--path SPEC`` gives: resolved into the parameters, then built."""
    return load_path(config.load(dotted={"follow.path": spec}).follow)


def test_waypoint_files_are_read_into_the_parameters(tmp_path):
    csv = tmp_path / "w.csv"
    csv.write_text("x_m,y_m\n0,0\n0.5,0\n1.0,0\n1.0,0.5\n")
    params = config.load(dotted={"follow.path": str(csv)})
    assert params.follow.path == "waypoints"
    assert params.follow.waypoints == ((0, 0), (0.5, 0), (1.0, 0), (1.0, 0.5))  # the file's points themselves
    np.testing.assert_allclose(load_path(params.follow).points, [[0, 0], [1, 0], [1, 0.5]])  # collinear merge
    toml = tmp_path / "w.toml"
    toml.write_text("points = [[0, 0], [1, 1]]\n")
    assert resolved_path(str(toml)).n_segments == 1


def test_a_path_that_doubles_back_is_kept_as_it_is():
    """Collinear points merge only where the path runs on in the same direction."""
    there_and_back = np.array([[0, 0], [0.5, 0], [0, 0], [0.5, 0]], dtype=float)
    np.testing.assert_array_equal(simplify(there_and_back, 0.01), [0, 1, 2, 3])
    assert list(simplify(np.array([[0, 0], [0.25, 0.001], [0.5, 0], [1.0, 0]]), 0.01)) == [0, 3]
    assert list(simplify(np.array([[0, 0], [0.5, 0], [0.495, 0], [1.0, 0]]), 0.01)) == [0, 3]  # 5 mm back


def test_the_error_is_the_distance_to_the_segment_not_its_line():
    p = Path(np.array([[0.0, 0.0], [1.0, 0.0]]))
    assert p.segment_error(0, [0.5, 0.2]) == pytest.approx(0.2)
    assert p.segment_error(0, [0.5, -0.2]) == pytest.approx(-0.2)
    assert p.segment_error(0, [795.0, 0.0]) == pytest.approx(794.0)  # carried far past the end
    assert p.segment_error(0, [-0.3, 0.4]) == pytest.approx(0.5)  # behind the start
    assert p.cross_track(0, [795.0, 0.0]) == pytest.approx(0.0)


@pytest.mark.parametrize(
    "name, text, message",
    [
        ("one.csv", "0,0\n", "at least two"),
        ("empty.csv", "", "holds no waypoints"),
        ("header.csv", "x,y\n", "holds no waypoints"),
        ("same.csv", "0,0\n0,0\n1,0\n", "coincide"),
        ("bad.csv", "0,0\n1,zero\n", "two numbers"),
        ("three.csv", "0,0,0\n1,0,0\n", "exactly two"),
        ("keys.toml", "point = [[0, 0], [1, 0]]\n", "expected only 'points"),
        ("broken.toml", "points = [[0, 0], \n", "not valid TOML"),
        ("w.txt", "0,0\n1,0\n", "valid are straight"),
    ],
)
def test_malformed_paths_are_one_line_errors(tmp_path, name, text, message):
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(ConfigError, match=message) as err:
        resolved_path(str(f))
    assert "\n" not in str(err.value)


def test_missing_file_folder_and_unknown_scenario(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        resolved_path("nowhere.csv")
    (tmp_path / "dir.csv").mkdir()
    with pytest.raises(ConfigError, match="is a folder"):
        resolved_path(str(tmp_path / "dir.csv"))
    with pytest.raises(ConfigError, match="valid are straight"):
        resolved_path("zigzag")
