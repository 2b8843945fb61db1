"""The controllers' parameter sections: the gait a ``gait`` run drives, and the path follower's settings."""

from __future__ import annotations

import math
from dataclasses import dataclass

from twin.params import PI_2, choice, flag, integer, num, pair_list, path_spec


@dataclass(frozen=True)
class Gait:
    """The default motion primitive."""

    kind: str = choice("square", ("square", "bisquare", "circle", "polygon", "fourier"), "gait in shape space")
    direction: str = choice("ccw", ("ccw", "cw"), "sense of traversal in the (alpha1, alpha2) plane")
    amplitude_rad: float = num(
        math.pi / 4, "rad", "estimate", "gait amplitude A (paper value lost)", 0.0, PI_2, lo_open=True
    )
    period_s: float = num(4.0, "s", "estimate", "gait period T (paper value lost)", 0.05, 600.0)
    cycles: int = integer(10, "option", "whole cycles per run", 1, 100000)
    profile: str = choice(
        "linear", ("linear", "smooth"), "edge profile: piecewise linear (paper) or (1 - cos)/2 with finite acceleration"
    )
    ellipse_ratio: float = num(
        1.0, "-", "option", "circle gait: alpha2 amplitude over alpha1 amplitude", 0.0, 10.0, lo_open=True
    )
    corners: tuple = pair_list(
        "alpha1, alpha2", "rad", "polygon gait corners ((alpha1, alpha2), ...) in traversal order"
    )
    fourier: tuple = pair_list(
        "alpha1, alpha2",
        "rad",
        "fourier gait: each joint's mean, then its cos(n phi) and sin(n phi) coefficients for n = 1..H, "
        "phi = 2 pi t / T (2 H + 1 rows)",
    )
    plant: str = choice("analytic", ("analytic", "twin"), "plant of a gait run")


@dataclass(frozen=True)
class Follow:
    """The event-triggered path follower and its primitives (docs/design.md §5.3 and §7)."""

    plant: str = choice("twin", ("twin", "analytic"), "plant of a path-following run")
    path: str = path_spec(
        "combined",
        "scenario straight, inclined or combined; waypoints (follow.waypoints); or "
        "a .csv/.toml waypoint file, read into follow.waypoints",
    )
    waypoints: tuple = pair_list("x, y", "m", "the path's waypoints ((x, y), ...) when follow.path = waypoints")
    path_length_m: float = num(1.5, "m", "paper", "length of the built-in scenario paths (about 1.5 m)", 0.1, 100.0)
    tolerance_m: float = num(
        0.01,
        "m",
        "option",
        "largest distance of a curve or waypoint from its straight segment when a path is simplified",
        1e-4,
        1.0,
    )
    threshold_m: float = num(
        0.10,
        "m",
        "estimate",
        "event threshold e_th on |e| (case 1; case 2 is 0.20; the paper picks 2-5x a 44 mm drift, values lost)",
        0.0,
        10.0,
        lo_open=True,
    )
    eval_every: int = integer(4, "paper", "the trigger is evaluated after every N translation primitives", 1, 1000)
    amplitude_rad: float = num(
        1.4,
        "rad",
        "estimate",
        "amplitude of both primitives (square translation, "
        "bi-square rotation); they share the start shape (A, A). At 1.4 rad the bi-square "
        "turns 0.12-0.19 rad per cycle (paper: 5-6 rad per 30)",
        0.0,
        PI_2,
        lo_open=True,
    )
    period_s: float = num(
        2.0,
        "s",
        "estimate",
        "period of one primitive (paper value lost); the distance per "
        "cycle hardly depends on it, so shorter is faster, until the motors lag",
        0.05,
        600.0,
    )
    steer_period_s: float = num(
        1.5,
        "s",
        "estimate",
        "steer: the period of the steering family and of its rotations on the spot (follow.period_s is rotate's); "
        "a shorter period swims and turns faster against a current, until the motors lag: 1.5 s kept the band in "
        "the most currents of 1, 1.25, 1.5, 1.75 and 2 s (docs/design.md §7.6)",
        0.05,
        600.0,
    )
    intercept_rad: float = num(
        0.22,
        "rad",
        "estimate",
        "after an event outside the band the swimmer heads back at this angle to the segment (inside the "
        "band, along it); 0.22 rad lets one evaluation window (4 x 5.8 cm) cross at most half of case 1's "
        "band",
        0.0,
        PI_2,
    )
    heading_tolerance_rad: float = num(
        0.05,
        "rad",
        "estimate",
        "rotation stops once the heading is within this (or half a rotation primitive) of the target",
        0.0,
        math.pi,
    )
    max_rotations: int = integer(80, "option", "most rotation primitives for one event", 1, 10000)
    time_limit_s: float = num(400.0, "s", "option", "a run stops here if the path's end is not reached", 1.0, 1e6)
    stall_primitives: int = integer(
        40,
        "option",
        "a run stops as stalled when its progress along the path "
        "(estimated) has not grown by follow.tolerance_m over this many primitives",
        4,
        100000,
    )
    anticipate: bool = flag(
        True,
        "also fire an event (kind anticipated) at an evaluation without a deviation when the error predicted "
        "for the next evaluation lies outside the band (leaving it, or coming back too slowly); false is the "
        "paper's trigger alone",
    )
    open_loop: bool = flag(False, "translation only after the initial alignment, no events")
    correction: str = choice(
        "rotate",
        ("rotate", "steer"),
        "how the swimmer corrects: rotate (the paper's: stop and turn with rotation primitives after an event) or "
        "steer (every cycle a gait of the steering family, by line-of-sight guidance, docs/design.md §7.6)",
    )
    turn_left_fourier: tuple = pair_list(
        "alpha1, alpha2",
        "rad",
        "steer: the rotation on the spot to the left (theta increases), a fourier loop (rows as gait.fourier's) "
        "entered at the family's anchor (-A, 0): the loop turning the most per cycle at 1.5 s within 1.4 rad at most "
        "1 cm/s (examples/turns/turns.toml, by scripts/gait_design.py turns; docs/design.md §7.6); as entered it "
        "must keep within the joint range, not within follow.amplitude_rad (it reaches 1.46 rad)",
        default=(
            (-0.6447126230140364, -0.2640740680794853),
            (-0.624706611493923, -0.3762068123895903),
            (-0.3115097807423081, -0.5113671335335399),
            (0.604170722506651, -0.4743695726265424),
            (0.44805566332990543, -0.315471035245531),
            (-0.05239798439523943, -0.0690302695870997),
            (-0.24238870220890726, 0.6593932387766624),
        ),
        prov="derived",
    )
    turn_right_fourier: tuple = pair_list(
        "alpha1, alpha2",
        "rad",
        "steer: the rotation on the spot to the right, a fourier loop (rows as gait.fourier's) entered at the "
        "family's anchor (-A, 0): the loop turning the most per cycle at 1.5 s within 1.4 rad at most 1 cm/s "
        "(examples/turns/turns.toml, by scripts/gait_design.py turns; docs/design.md §7.6); as entered it must keep "
        "within the joint range, not within follow.amplitude_rad (it reaches 1.41 rad)",
        default=(
            (0.4964964933778866, -0.08254518771842473),
            (0.45684029340018195, 0.3846755597141034),
            (-0.5692586049946493, -0.6634603732954885),
            (0.6021058327452662, 0.2789816600959338),
            (0.06877398676798666, 0.2379309613119823),
            (-0.5402424407441397, 0.6026305036265382),
            (0.4097329211639955, -0.5459000648847959),
        ),
        prov="derived",
    )
    lookahead_cycles: float = num(
        6.0,
        "-",
        "estimate",
        "steer: the line-of-sight look-ahead, in the straight gait's distances per cycle (the swimmer aims at the "
        "path this far ahead of its projection)",
        0.5,
        100.0,
    )

    @property
    def primitive_period_s(self) -> float:
        """The period of the primitives this correction runs, s: follow.steer_period_s to steer, else
        follow.period_s."""
        return self.steer_period_s if self.correction == "steer" else self.period_s
