"""The environments' parameters: a preset and dotted overrides resolved as the command line's ``--set`` resolves
them, and the randomisation drawn at every reset, only of what the twin rewrites in place (no model compiled)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from purcell_twin.settings import config
from purcell_twin.settings.params import Params
from twin.errors import ConfigError

# What a reset may change without compiling a new model (TwinPlant.write_water): the hydrodynamic coefficients
# (twin.coefficients' table, which the added-mass hook reads at every step), the float's drag coefficient (one
# of its entries), the water (density, viscosity and current: MuJoCo's medium and the hook's) and the simulated
# motion capture (made anew at every reset). Everything else is held by the compiled model (twin.mjcf: the
# geometry, masses and inertias, the motors, the joint range, the timestep and integrator, hydro.model and
# hydro.float_drag), the firmware (pd.*, the encoders) or the hook's layout (hydro.added_mass_form, the switches)
IN_PLACE_PREFIXES = ("hydro.", "fluid.", "float.C_D", "mocap.delay_s", "mocap.noise_m", "mocap.noise_rad", "mocap.loss")
HYDRO_PREFIXES = ("hydro.", "float.C_D")  # coefficients only the twin's own hydrodynamics (morison) reads
NUMERIC_KINDS = ("num", "optnum")


def number(name: str, value: Any, unit: str, high: float = math.inf, low_open: bool = False) -> float:
    """A keyword argument that must be a finite number in [0, high] ((0, high] with ``low_open``), as a float;
    else one error naming it and its range."""
    bad = isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
    if bad or value < 0 or (low_open and value == 0) or value > high:
        right = ")" if high == math.inf else "]"
        raise ConfigError(f"{name} = {value!r}: valid {'(' if low_open else '['}0, {high:g}{right} {unit}".rstrip())
    return float(value)


def resolve(preset: str, overrides: Mapping[str, Any]) -> Params:
    """The parameters of a preset with dotted overrides (``{"hydro.C_D": 1.6}``), as ``--preset P --set
    KEY=VALUE`` resolves them (purcell_twin.settings.config.load): one error naming a bad field and its range."""
    return config.load(preset, (), dict(overrides))


def _in_place(path: str) -> bool:
    return any(path == p or (p.endswith(".") and path.startswith(p)) for p in IN_PLACE_PREFIXES)


class Randomisation:
    """Uniform draws of dotted parameters at every reset, from ranges checked once against the parameters'
    own ranges; only parameters the twin rewrites in place (:data:`IN_PLACE_PREFIXES`) may be drawn."""

    def __init__(self, base: Params, ranges: Mapping[str, Any] | None):
        self.base = base
        self.ranges: dict[str, tuple[float, float]] = {}
        for path, bounds in (ranges or {}).items():
            self.ranges[path] = self._checked(path, bounds)
        if self.ranges:  # both ends at once: a cross-field check (config.validate) sees them together
            for end in (0, 1):
                config.apply(base, dotted={p: r[end] for p, r in self.ranges.items()})

    def _checked(self, path: str, bounds: Any) -> tuple[float, float]:
        kind = config.field_meta(path)["kind"]  # an unknown path: ConfigError naming it
        if kind not in NUMERIC_KINDS:
            raise ConfigError(f"randomize[{path!r}]: not a real number (its kind: {kind}); only real numbers are drawn")
        if not _in_place(path):
            raise ConfigError(
                f"randomize[{path!r}]: held by the compiled model, the firmware or the added-mass hook, so drawing "
                f"it would need a new model at every reset; valid: the numbers under "
                f"{', '.join(IN_PLACE_PREFIXES)} (set it once as a keyword argument instead)"
            )
        if self.base.hydro.model != "morison" and path.startswith(HYDRO_PREFIXES):
            raise ConfigError(
                f"randomize[{path!r}]: has no effect with hydro.model = {self.base.hydro.model} (MuJoCo's own "
                "fluid model); valid with hydro.model = morison, or draw fluid.* instead"
            )
        try:
            low, high = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise ConfigError(f"randomize[{path!r}] = {bounds!r}: expected a (low, high) pair of numbers") from None
        if not low <= high:
            raise ConfigError(f"randomize[{path!r}] = ({low:g}, {high:g}): low must not exceed high")
        for value in (low, high):  # the parameter's own range, in its own words
            config.apply(self.base, dotted={path: value})
        return low, high

    def draw(self, rng: np.random.Generator) -> Params:
        """The base parameters with every randomised one drawn uniformly from its range (in the order given)."""
        if not self.ranges:
            return self.base
        values = {path: float(rng.uniform(low, high)) for path, (low, high) in self.ranges.items()}
        return config.apply(self.base, dotted=values)
