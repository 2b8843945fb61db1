"""MuJoCo's C functions from the library the ``mujoco`` wheel ships, declared for calls from numba-compiled
loops (pointers from ``MjModel._address`` and ``MjData._address``): the same functions the Python bindings
call, without a return to Python between steps.

That glue rests on things the bindings do not promise (a private attribute, the library's file, its
exports), so it is probed before use: :func:`probe` (once per process) says why the compiled loop cannot
run here, or None; on a failure it prints one warning line and TwinPlant runs the Python loop instead
(``sim.loop = python``: the same trajectory, slower). Code that calls :func:`steps`, ``twin.hydro._steps``
or ``twin.control_loop``'s loops checks :func:`available` first: a compiled function naming a C function
the process cannot resolve crashes it when numba links it, with no exception to catch. (The library is
also loaded at import, quietly, so that such a call still links wherever the library is found.)"""

from __future__ import annotations

import ctypes
import functools
import sys
import threading
from pathlib import Path

import llvmlite.binding as llvm
import mujoco
from numba import njit, types

# The functions are declared by name and linked when a compiled function is loaded, so that numba can
# cache what calls them (a ctypes function would bake this process's addresses into the compiled code).
_MODEL_DATA = types.void(types.intp, types.intp)  # (const mjModel*, mjData*)
mj_step = types.ExternalFunction("mj_step", _MODEL_DATA)
mj_step1 = types.ExternalFunction("mj_step1", _MODEL_DATA)
mj_step2 = types.ExternalFunction("mj_step2", _MODEL_DATA)
mj_factorM = types.ExternalFunction("mj_factorM", _MODEL_DATA)

REQUIRED = tuple(f.symbol for f in (mj_step, mj_step1, mj_step2, mj_factorM))  # every one the loops call
POINTER = "_address"  # the bindings' (private) attribute: the address of the C struct, an int
MAPS = "/proc/self/maps"  # Linux: the files mapped into this process
SLOWDOWN = 3  # the Python loop's wall time over the compiled loop's (README's benchmark: morison, 0.214 / 0.073 s)
WARNING = (
    "purcell-twin: warning: the compiled control loop is unavailable ({reason}); running the Python loop "
    f"(sim.loop = python), about {SLOWDOWN}x slower"
)


class Unavailable(Exception):
    """Why the compiled loop cannot call MuJoCo's C functions in this process."""


def library_path() -> str:
    """The MuJoCo shared library the bindings run on: the file mapped into this process under that name
    (Linux: the bindings' extension modules link it, NEEDED libmujoco.so.X with RUNPATH $ORIGIN, so it is
    loaded once ``mujoco`` is imported), else the one the wheel ships in the mujoco package's own folder."""
    try:
        with open(MAPS, encoding="utf-8", errors="replace") as maps:
            fields = [line.split(maxsplit=5) for line in maps if "libmujoco" in line]
    except OSError:  # not Linux
        fields = []
    mapped = sorted({f[5].strip() for f in fields if len(f) == 6 and Path(f[5].strip()).name.startswith("libmujoco")})
    existing = [path for path in mapped if Path(path).is_file()]
    if existing:
        return existing[0]
    folder = Path(mujoco.__file__).parent
    found = [
        *sorted(folder.glob("libmujoco.so*")),
        *sorted(folder.glob("libmujoco*.dylib")),
        *folder.glob("mujoco*.dll"),
    ]
    if not found:
        raise Unavailable(f"no MuJoCo shared library mapped into this process nor in {folder}")
    return str(found[0])


def _load() -> str:
    """Load the library for numba's linker (llvmlite: its exports resolve the declared names); its path."""
    path = library_path()
    try:
        llvm.load_library_permanently(path)
    except RuntimeError as exc:
        raise Unavailable(f"cannot load {path}: {_said(exc).removeprefix(f'{path}: ')}") from exc
    return path


def _said(exc: BaseException) -> str:
    """An exception's message on one line (its first)."""
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def _check() -> None:
    """Raise :class:`Unavailable` unless the compiled loop can run: the pointer attribute, the library
    loaded, every function in :data:`REQUIRED` resolved by llvmlite to that library's own export, the
    library the version the bindings were built on, and a compiled call that links (:func:`steps` with no
    step: loaded from numba's cache but for the first run after an install)."""
    for cls in (mujoco.MjModel, mujoco.MjData):
        if not hasattr(cls, POINTER):
            raise Unavailable(f"mujoco {mujoco.__version__}'s {cls.__name__} has no {POINTER}")
    path = _load()
    name = Path(path).name
    try:
        library = ctypes.CDLL(path)  # the same handle as llvmlite's (the file is loaded already)
    except OSError as exc:
        raise Unavailable(f"cannot open {path}: {_said(exc)}") from exc
    missing = [f for f in REQUIRED if llvm.address_of_symbol(f) is None or not hasattr(library, f)]
    if missing:
        raise Unavailable(f"{name} does not export {', '.join(missing)}")
    elsewhere = [
        f for f in REQUIRED if llvm.address_of_symbol(f) != ctypes.cast(getattr(library, f), ctypes.c_void_p).value
    ]
    if elsewhere:
        raise Unavailable(f"{', '.join(elsewhere)} would link to another library than {name}")
    library.mj_version.restype = ctypes.c_int
    if library.mj_version() != mujoco.mj_version():
        raise Unavailable(f"{name} is MuJoCo {library.mj_version()}, the bindings {mujoco.mj_version()}")
    try:
        steps(0, 0, 0)  # type: ignore[call-arg]  # numba's stubs see a Dispatcher
    except Exception as exc:  # numba's errors: a failure to type, lower or load the call
        raise Unavailable(f"numba cannot compile a call of {name}: {type(exc).__name__}: {_said(exc)}") from exc


@functools.cache
def probe() -> str | None:
    """Why the compiled loop cannot run in this process (printing :data:`WARNING` on stderr), or None if it
    can. Cached: it runs once per process (``probe.cache_clear()`` runs it anew, as the tests do)."""
    try:
        _check()
    except Exception as exc:  # whatever the cause, the Python loop still runs
        reason = _said(exc) if isinstance(exc, Unavailable) else f"{type(exc).__name__}: {_said(exc)}"
        print(WARNING.format(reason=reason), file=sys.stderr)
        return reason
    return None


def pointers(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, int]:
    """The C structs' addresses, the loops' first two arguments (once :func:`available`)."""
    return getattr(model, POINTER), getattr(data, POINTER)


_PROBING = threading.Lock()  # plants built in two threads at once probe (and warn) once


def available() -> bool:
    """Whether the compiled loop can call MuJoCo's C functions here (:func:`probe`)."""
    with _PROBING:
        return probe() is None


try:  # at import, as before, but quietly: direct callers of the compiled functions resolve them
    _load()
except Exception:  # the probe finds it again and says why
    pass


@njit(nogil=True, cache=True)
def steps(model_ptr, data_ptr, n):
    """``n`` calls of ``mj_step`` in one compiled loop."""
    for _ in range(n):
        mj_step(model_ptr, data_ptr)
