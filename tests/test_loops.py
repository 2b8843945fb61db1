"""Operations on Fourier loops in shape space: a later start, the phase alignment, the blend, and the mirror
image, which swims as fast and turns the other way (a symmetry of the swimmer)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.shape_space import fourier_peak
from purcell_twin.optimise.loops import aligned, blended, mirrored, started_later
from purcell_twin.runs.commands import evaluate
from purcell_twin.settings import config

# a three-harmonic loop about an offset mean (it turns as it swims), within 1.4 rad
LOOP = np.array([[0.2, 0.15], [0.7, -0.1], [0.05, 0.75], [0.2, 0.0], [0.0, -0.1], [0.05, 0.02], [-0.03, 0.04]])


def _series(rows: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """alpha at the phases ``phase`` (rad of the period), summed term by term."""
    alpha = np.tile(rows[0], (len(phase), 1))
    for n in range(1, (len(rows) - 1) // 2 + 1):
        alpha += np.outer(np.cos(n * phase), rows[2 * n - 1]) + np.outer(np.sin(n * phase), rows[2 * n])
    return alpha


def test_a_later_start_is_the_same_loop_shifted_in_time():
    phase = np.linspace(0.0, 2 * np.pi, 50, endpoint=False)
    later = started_later(LOOP, 0.9)
    np.testing.assert_allclose(_series(later, phase), _series(LOOP, phase + 0.9), atol=1e-12)
    np.testing.assert_allclose(started_later(later, -0.9), LOOP, atol=1e-12)


def test_alignment_undoes_a_shift_and_a_blend_stays_within_both_loops_bound():
    """A loop started 1.234 rad later is brought back to the reference to 1e-6 rad (the bounded refinement; the
    grid alone is within half a degree); a blend of two loops within 1.4 rad stays within it (a convex
    combination of two loops, each bounded), and its ends are the loops themselves."""
    np.testing.assert_allclose(aligned(started_later(LOOP, 1.234), LOOP), LOOP, atol=1e-6)
    other = started_later(mirrored(LOOP)[:, ::-1], 2.0)
    for share in (0.0, 0.3, 0.7, 1.0):
        assert fourier_peak(blended(LOOP, other, share)) <= max(fourier_peak(LOOP), fourier_peak(other)) + 1e-12
    np.testing.assert_allclose(blended(LOOP, other, 0.0), LOOP)
    np.testing.assert_allclose(blended(LOOP, other, 1.0), aligned(other, LOOP))


def _steady(rows: np.ndarray, plant: str) -> dict:
    dotted = {"gait.plant": plant, "gait.kind": "fourier", "gait.fourier": rows.tolist(), "gait.period_s": 2.0}
    return evaluate("gait", config.load("symmetric", dotted=dotted | {"gait.cycles": 10}))["steady"]


# the analytic model's integrator (sim.rtol 1e-8) leaves the two runs 2.2e-8 apart in speed, 2.3e-9 rad in turn;
# the twin's model is built mirror-symmetric and its runs agree to 2e-16
@pytest.mark.parametrize("plant, tolerance", [("analytic", 1e-7), ("twin", 1e-12)])
def test_the_mirror_image_swims_as_fast_and_turns_the_other_way(plant, tolerance):
    """The symmetric swimmer reflected about its central link is itself, so the loop -alpha swims at the same
    speed, as far along the start's axis and as far across it the other way, and turns by the opposite angle per
    cycle (the loop turns 0.02 rad per cycle on the analytic model,
    0.034 on the twin)."""
    ahead, mirror = _steady(LOOP, plant), _steady(mirrored(LOOP), plant)
    assert abs(ahead["dtheta_per_cycle_rad"]) > 0.01, ahead
    assert mirror["speed_mps"] == pytest.approx(ahead["speed_mps"], rel=tolerance)
    assert mirror["dtheta_per_cycle_rad"] == pytest.approx(-ahead["dtheta_per_cycle_rad"], abs=tolerance)
    # reflected about the start's x axis, not reversed: the same way along it, the other way across it
    stride = float(np.hypot(ahead["dx_per_cycle_m"], ahead["dy_per_cycle_m"]))
    assert mirror["dx_per_cycle_m"] == pytest.approx(ahead["dx_per_cycle_m"], abs=tolerance * stride)
    assert mirror["dy_per_cycle_m"] == pytest.approx(-ahead["dy_per_cycle_m"], abs=tolerance * stride)
