"""Path planner: curves split to a tolerance, contiguous segments, scenarios, waypoint files and their errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.path import Path, arc, load_path, point_segment_distance, scenario, simplify
from twin.errors import ConfigError

finite = st.floats(-10, 10, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(cx=finite, cy=finite, radius=st.floats(0.05, 5.0), start=st.floats(-math.pi, math.pi),
       sweep=st.floats(-2 * math.pi, 2 * math.pi).filter(lambda s: abs(s) > 1e-3), tol=st.floats(1e-4, 0.05))
def test_every_point_of_an_arc_is_within_tolerance_of_its_segment(cx, cy, radius, start, sweep, tol):
    pts = arc((cx, cy), radius, start, start + sweep, tol)
    n = len(pts) - 1
    u = np.linspace(0, 1, 201)
    for k in range(n):  # the arc between vertices k and k + 1 against chord k
        phi = start + sweep * (k + u) / n
        curve = np.c_[cx + radius * np.cos(phi), cy + radius * np.sin(phi)]
        assert point_segment_distance(curve, pts[k], pts[k + 1]).max() <= tol * (1 + 1e-9) + 1e-12
    np.testing.assert_allclose(pts[0], [cx + radius * math.cos(start), cy + radius * math.sin(start)], atol=1e-12)
    np.testing.assert_allclose(pts[-1], [cx + radius * math.cos(start + sweep),
                                         cy + radius * math.sin(start + sweep)], atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(finite, finite), min_size=2, max_size=40), st.floats(1e-3, 1.0))
def test_simplified_samples_stay_within_tolerance_and_segments_are_contiguous(samples, tol):
    pts = np.array(samples)
    index = simplify(pts, tol)
    # contiguous: the kept samples run in order from the first to the last, each segment starting where
    # the previous one ended, so together they cover every sample exactly once
    assert index[0] == 0 and index[-1] == len(pts) - 1 and np.all(np.diff(index) > 0)
    for i, j in zip(index[:-1], index[1:]):
        assert point_segment_distance(pts[i:j + 1], pts[i], pts[j]).max() <= tol + 1e-9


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


def test_waypoint_files(tmp_path):
    csv = tmp_path / "w.csv"
    csv.write_text("x_m,y_m\n0,0\n0.5,0\n1.0,0\n1.0,0.5\n")
    path = load_path(str(csv), 1.5, 0.01)
    np.testing.assert_allclose(path.points, [[0, 0], [1, 0], [1, 0.5]])  # the collinear point merges
    toml = tmp_path / "w.toml"
    toml.write_text("points = [[0, 0], [1, 1]]\n")
    assert load_path(str(toml), 1.5, 0.01).n_segments == 1


@pytest.mark.parametrize("name, text, message", [
    ("one.csv", "0,0\n", "at least two"),
    ("same.csv", "0,0\n0,0\n1,0\n", "coincide"),
    ("bad.csv", "0,0\n1,zero\n", "two numbers"),
    ("three.csv", "0,0,0\n1,0,0\n", "exactly two"),
    ("keys.toml", "point = [[0, 0], [1, 0]]\n", "expected only 'points"),
    ("broken.toml", "points = [[0, 0], \n", "not valid TOML"),
    ("w.txt", "0,0\n1,0\n", "valid scenarios"),
])
def test_malformed_paths_are_one_line_errors(tmp_path, name, text, message):
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(ConfigError, match=message) as err:
        load_path(str(f), 1.5, 0.01)
    assert "\n" not in str(err.value)


def test_missing_file_and_unknown_scenario():
    with pytest.raises(ConfigError, match="no such file"):
        load_path("nowhere.csv", 1.5, 0.01)
    with pytest.raises(ConfigError, match="valid scenarios"):
        load_path("zigzag", 1.5, 0.01)
