"""MuJoCo's C functions from the library the ``mujoco`` wheel ships, declared for calls from numba-compiled
loops (pointers from ``MjModel._address`` and ``MjData._address``): the same functions the Python bindings
call, without a return to Python between steps."""

from __future__ import annotations

import ctypes
from pathlib import Path

import mujoco
from numba import njit


def _library() -> ctypes.CDLL:
    found = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*")) + sorted(
        Path(mujoco.__file__).parent.glob("libmujoco*.dylib")
    )
    if not found:
        raise ImportError(f"no MuJoCo shared library beside {mujoco.__file__}")
    return ctypes.CDLL(str(found[0]))


_LIB = _library()


def _declare(name: str):
    function = getattr(_LIB, name)
    function.argtypes, function.restype = (ctypes.c_void_p, ctypes.c_void_p), None
    return function


mj_step = _declare("mj_step")
mj_step1 = _declare("mj_step1")
mj_step2 = _declare("mj_step2")
mj_factorM = _declare("mj_factorM")


@njit(nogil=True)
def steps(model_ptr, data_ptr, n):
    """``n`` calls of ``mj_step`` in one compiled loop."""
    for _ in range(n):
        mj_step(model_ptr, data_ptr)
