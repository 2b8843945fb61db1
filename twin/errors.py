"""Domain exceptions: bad configuration and diverged simulations."""

from __future__ import annotations


class ConfigError(ValueError):
    """A parameter, path or option is invalid; the message is one line naming the field and valid range."""


class SimulationDiverged(RuntimeError):
    """The simulation produced a non-finite state or a MuJoCo warning; carries time and state."""

    def __init__(self, message: str, time_s: float, state: object = None):
        super().__init__(f"{message} at t = {time_s:.4f} s")
        self.time_s = time_s
        self.state = state


class Terminated(KeyboardInterrupt):
    """SIGTERM (``timeout``, a scheduler, a container stop): stops a run as Ctrl-C does, status ``terminated``."""


def stop_status(exc: BaseException) -> str:
    """The status of a run stopped by ``exc``: ``terminated``, ``interrupted`` or ``diverged: ...``."""
    if isinstance(exc, Terminated):
        return "terminated"
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted"
    return f"diverged: {exc}"
