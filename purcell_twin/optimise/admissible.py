"""Which gaits a search admits, judged before any run: a loop that winds around no part of shape space more than
once per cycle and, on a plant without motors, asks no joint to outrun them (docs/design.md §9.2)."""

from __future__ import annotations

import numpy as np

from controllers.gaits import gait_from_params
from controllers.shape_space import largest_winding
from purcell_twin.runs.plants import plant_kind

TURN_SAMPLES = 720  # joint angles per period for the winding number: half a degree of phase apart


def refused(params) -> tuple[str, float] | None:
    """Why a gait is not one of the search's, before any run, and how far from it (relative); None if it is.
    Its loop may wind around no part of shape space more than once per cycle: at a given period, a loop
    traversed twice, or with an inner loop of the same sense, is a faster gait in disguise. On a plant without
    motors (the analytic model's joints follow any reference) its joints may not be asked to move faster than
    the motors' no-load speed, which no motor of the robot exceeds."""
    gait = gait_from_params(params)
    alpha, alpha_dot, _ = gait(np.arange(TURN_SAMPLES) * gait.period_s / TURN_SAMPLES)
    winds = largest_winding(alpha)
    if winds > 1:
        return f"its loop winds {winds} times around a part of shape space per cycle", winds - 1.0
    fastest = float(np.max(np.abs(alpha_dot)))
    limit = params.motor.no_load_speed_rad_s
    if not plant_kind(params.gait.plant).motors and fastest > limit:
        why = f"it asks a joint for {fastest:.3g} rad/s, beyond the motors' no-load {limit:.3g} rad/s"
        return why, fastest / limit - 1
    return None
