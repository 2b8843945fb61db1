"""Ctrl-C and SIGTERM as a clean stop, through a stop token handed to the long loops (each control period
of the twin, each cycle, each primitive, the servers and the worker pool): whoever runs the twin sets the
token (a signal handler, a GUI's stop button, a supervising program) and the loops raise the request at
their next check point as ``KeyboardInterrupt`` or ``Terminated``. An exception raised by a signal handler
itself could land inside a C extension or a numba dispatcher and come out as a ``SystemError``, or inside
a ``__del__`` and be lost, hence a request, not a raise. A second Ctrl-C raises at once."""

from __future__ import annotations

import signal

from twin.errors import Terminated


class StopToken:
    """A stop request, raised at the loops' check points; a fresh token never stops anything."""

    def __init__(self) -> None:
        self.requested: type[BaseException] | None = None

    def request(self, kind: type[BaseException] = KeyboardInterrupt) -> None:
        """Ask the run to stop (``KeyboardInterrupt``: interrupted; ``Terminated``: terminated)."""
        self.requested = kind

    def check(self) -> None:
        """A check point: raise the stop that was asked for, if any."""
        if self.requested is not None:
            raise self.requested()


def install(token: StopToken) -> dict:
    """Ctrl-C and SIGTERM request a stop of ``token`` from now on; the previous handlers, for
    :func:`uninstall`."""

    def on_signal(signum, frame) -> None:
        if signum == signal.SIGINT and token.requested is KeyboardInterrupt:
            raise KeyboardInterrupt  # the second Ctrl-C: the user insists
        token.request(Terminated if signum == signal.SIGTERM else KeyboardInterrupt)

    return {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}


def uninstall(previous: dict) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler)
