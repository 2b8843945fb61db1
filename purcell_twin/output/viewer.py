"""Where a run's rerun recording goes: an .rrd file, the native viewer, or a web viewer served on this
machine only (127.0.0.1 unless the user binds another address); or nowhere (headless)."""

from __future__ import annotations

import ctypes
import functools
import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import quote

from twin.errors import ConfigError

if TYPE_CHECKING:
    import rerun as rr

APPLICATION_ID = "purcell-twin"
PR_SET_PDEATHSIG = 1  # prctl(2) option, <linux/prctl.h>


@dataclass(frozen=True)
class ViewerOptions:
    """The user's choice: ``rrd`` path, ``spawn`` the native viewer, ``serve`` the web viewer on ``bind``."""

    rrd: str | None = None
    spawn: bool = False
    serve: bool = False
    bind: str = "127.0.0.1"

    @property
    def headless(self) -> bool:
        return not (self.rrd or self.spawn or self.serve)


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host if host not in ("0.0.0.0", "::") else "127.0.0.1", 0))
        return s.getsockname()[1]


def _rerun_executable(option: str) -> str:
    """The rerun viewer binary itself, for ``option``: the one rerun-sdk bundles in its ``rerun_cli`` package,
    else a ``rerun`` next to this interpreter, else the one on PATH. (The ``rerun`` command rerun-sdk installs
    is a Python launcher that runs the binary as a child of its own, out of reach of a signal to the launcher.)"""
    spec = importlib.util.find_spec("rerun_cli")
    bundled = [Path(spec.origin).with_name("rerun")] if spec is not None and spec.origin else []
    for candidate in [*bundled, Path(sys.executable).with_name("rerun")]:
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    found = shutil.which("rerun")
    if not found:
        raise ConfigError(f"{option}: the rerun viewer binary was not found (is rerun-sdk installed?)")
    return found


def _die_with(parent_pid: int, prctl) -> None:
    """In the viewer's child process before it runs: be sent SIGTERM when the parent dies, even by SIGKILL
    (Linux's PR_SET_PDEATHSIG, through ``prctl``, looked up before the fork), and end now if it already has."""
    prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent_pid:
        os.kill(os.getpid(), signal.SIGTERM)


class WebViewerServer:
    """The bundled ``rerun --serve-web`` in a child process, bound to one address: a gRPC proxy the run
    streams to and the web viewer that shows it. Stop it with :meth:`stop` (or leave the ``with``); on Linux
    it also ends when this process dies, however it dies."""

    def __init__(self, bind: str = "127.0.0.1", timeout_s: float = 20.0):
        self.bind = bind
        self.host = "127.0.0.1" if bind in ("0.0.0.0", "::") else bind
        self.grpc_port, self.web_port = _free_port(bind), _free_port(bind)
        die_with_us = None
        if sys.platform.startswith("linux"):
            die_with_us = functools.partial(_die_with, os.getpid(), ctypes.CDLL(None, use_errno=True).prctl)
        self.process = subprocess.Popen(
            [
                _rerun_executable("--serve"),
                "--serve-web",
                "--bind",
                bind,
                "--port",
                str(self.grpc_port),
                "--web-viewer-port",
                str(self.web_port),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,  # a group of its own: see stop
            preexec_fn=die_with_us,
        )
        deadline = time.monotonic() + timeout_s
        while not all(self._accepts(p) for p in (self.grpc_port, self.web_port)):
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise ConfigError(f"--serve: the rerun web viewer did not start on {bind}")
            time.sleep(0.1)

    def _accepts(self, port: int) -> bool:
        with socket.socket() as s:
            s.settimeout(0.2)
            return s.connect_ex((self.host, port)) == 0

    @property
    def grpc_url(self) -> str:
        return f"rerun+http://{self.host}:{self.grpc_port}/proxy"

    @property
    def url(self) -> str:
        """The address to open in a browser."""
        return f"http://{self.host}:{self.web_port}/?url={quote(self.grpc_url, safe='')}"

    def stop(self) -> None:
        """Stop the server and whatever it started (its process group); again, or once it is gone, nothing."""
        if self.process.poll() is None:
            self._signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._signal(signal.SIGKILL)
                self.process.wait()

    def _signal(self, sig) -> None:
        try:
            if hasattr(os, "killpg"):
                os.killpg(self.process.pid, sig)
            else:
                self.process.send_signal(sig)
        except ProcessLookupError:
            pass  # it ended since it was polled

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def check_bind(address: str) -> None:
    """Refuse an address this machine cannot listen on, before the run."""
    try:
        with socket.socket(socket.AF_INET6 if ":" in address else socket.AF_INET) as s:
            s.bind((address, 0))
    except (OSError, UnicodeError) as exc:
        raise ConfigError(
            f"--bind {address}: this machine cannot listen on that address "
            f"({getattr(exc, 'strerror', None) or exc}); e.g. 127.0.0.1 (this machine only) or 0.0.0.0"
        ) from None


def check_spawn() -> None:
    """Refuse --spawn, before the run, where the native viewer has no display to open on (Linux without X11
    or Wayland: a server, a container, an ssh session)."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError(
            "--spawn: no display to open the native rerun viewer on (DISPLAY and WAYLAND_DISPLAY are unset); "
            "save the recording with --rrd FILE or serve it to a browser with --serve"
        )


def new_stream(name: str) -> rr.RecordingStream:
    """A recording stream of its own: ``name`` and a fresh UUID as its recording id, so that recordings
    opened together never merge."""
    import rerun as rr  # lazy: a headless run never loads rerun

    return rr.RecordingStream(APPLICATION_ID, recording_id=f"{name}-{uuid.uuid4()}")


def open_stream(options: ViewerOptions, name: str) -> tuple[rr.RecordingStream | None, WebViewerServer | None]:
    """A recording stream with the sinks the options ask for (None when headless), and the web server.
    The caller has checked ``options.rrd`` and ``options.bind``."""
    if options.headless:
        return None, None
    import rerun as rr  # lazy: a headless run never loads rerun

    rec = new_stream(name)
    sinks: list[Any] = []  # rerun's FileSink and GrpcSink
    server = None
    if options.rrd:
        sinks.append(rr.FileSink(str(options.rrd)))
    if options.spawn:
        port = _free_port("127.0.0.1")
        rr.spawn(port=port, connect=False, executable_path=_rerun_executable("--spawn"), recording=rec)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
    if options.serve:
        server = WebViewerServer(options.bind)
        sinks.append(rr.GrpcSink(server.grpc_url))
    rec.set_sinks(*sinks)
    return rec, server
