"""The follower's primitives characterised on a plant before a run, from its recorded truth (as a tank with a
precise tracker would measure them), then given their roles by the controllers."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from controllers.primitives import (
    ANCHOR_TURNS,
    CHARACTERISATION_CYCLES,
    Primitive,
    anchor_rotations,
    assign_roles,
    candidate_gaits,
    forward_sense,
    steering_gaits,
    steering_senses,
)
from twin.errors import ConfigError
from twin.joint_motion import JointReference
from twin.se2 import relative


def characterise(plant, gait: JointReference, before: JointReference | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Run a gait from rest on the plant, CHARACTERISATION_CYCLES times, or once after as many cycles of the gait
    ``before``; the body-frame profile of its last cycle (times, motions)."""
    lead_in = [gait] * (CHARACTERISATION_CYCLES - 1) if before is None else [before] * CHARACTERISATION_CYCLES
    plant.reset(shape=(gait if before is None else before).start)
    for cycle in [*lead_in, gait]:
        plant.set_reference(cycle)
        plant.advance(cycle.period_s)
    traj = plant.trajectory()
    t0 = traj.t[-1] - gait.period_s
    last = traj.t >= t0 - 1e-9
    return traj.t[last] - t0, relative(traj.pose[last][0], traj.pose[last])


def measured(plant, gaits: Mapping[str, JointReference]) -> dict[str, Primitive]:
    """Each gait characterised on ``plant``, by name."""
    return {name: Primitive(name, gait, *characterise(plant, gait)) for name, gait in gaits.items()}


def with_successions(plant, primitives: Mapping[str, Primitive]) -> dict[str, Primitive]:
    """Each primitive with its profile after each of ``primitives`` (itself included), characterised on ``plant``
    (Primitive.after)."""
    gaits = {name: prim.gait for name, prim in primitives.items()}
    return {
        name: dataclasses.replace(
            prim,
            after_profiles={previous: characterise(plant, prim.gait, before) for previous, before in gaits.items()},
        )
        for name, prim in primitives.items()
    }


def library(
    plant, amplitude_rad: float, period_s: float, correction: str = "rotate", turn_loops=()
) -> dict[str, Primitive]:
    """The follower's library characterised on ``plant``: to rotate, the candidate gaits with their roles; to
    steer, the straight square's senses from the steering anchor (-A, 0), then the family in the one that swims
    forward (the square as ``translate``) and the two loops ``turn_loops`` (Fourier rows: follow.turn_left_fourier,
    follow.turn_right_fourier) entered at the anchor as the rotations."""
    if correction != "steer":
        return assign_roles(measured(plant, candidate_gaits(amplitude_rad, period_s)))
    senses = measured(plant, steering_senses(amplitude_rad, period_s))
    gaits = steering_gaits(amplitude_rad, period_s, forward_sense(senses, ("a", "b")))
    family = measured(plant, {name: gait for name, gait in gaits.items() if name != "straight"})  # measured above
    rotations = measured(plant, anchor_rotations(amplitude_rad, period_s, turn_loops))
    turns = {name: float(rotations[name].net[2]) for name in ANCHOR_TURNS}
    if not turns["turn_left"] > 0 > turns["turn_right"]:
        raise ConfigError(
            "follow.turn_left_fourier and follow.turn_right_fourier must turn left and right on the plant, entered at "
            f"the steering anchor; they turn {turns['turn_left']:+.3f} and {turns['turn_right']:+.3f} rad per cycle"
        )
    return with_successions(plant, family | assign_roles({**senses, **rotations}, ("a", "b"), ANCHOR_TURNS))
