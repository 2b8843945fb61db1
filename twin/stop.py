"""Ctrl-C and SIGTERM as a clean stop. While a command runs, either signal only sets a request, and the
long loops (each control period of the twin, each cycle, each primitive, the servers and the worker
pool) raise it at their next check point as ``KeyboardInterrupt`` or ``Terminated``. An exception raised
by the handler itself could land inside a C extension or a numba dispatcher and come out as a
``SystemError``, or inside a ``__del__`` and be lost. A second Ctrl-C raises at once."""

from __future__ import annotations

import signal

from twin.errors import Terminated

_requested: type[BaseException] | None = None


def _on_signal(signum, frame) -> None:
    global _requested
    if signum == signal.SIGINT and _requested is KeyboardInterrupt:
        raise KeyboardInterrupt  # the second Ctrl-C: the user insists
    _requested = Terminated if signum == signal.SIGTERM else KeyboardInterrupt


def install() -> dict:
    """Handle Ctrl-C and SIGTERM as stop requests from now on; the previous handlers, for :func:`uninstall`."""
    global _requested
    _requested = None
    return {sig: signal.signal(sig, _on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}


def uninstall(previous: dict) -> None:
    global _requested
    _requested = None
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def check() -> None:
    """A check point: raise the stop that was asked for, if any."""
    if _requested is not None:
        raise _requested()
