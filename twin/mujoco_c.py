"""MuJoCo's C functions from the library the ``mujoco`` wheel ships, declared for calls from numba-compiled
loops (pointers from ``MjModel._address`` and ``MjData._address``): the same functions the Python bindings
call, without a return to Python between steps."""

from __future__ import annotations

from pathlib import Path

import llvmlite.binding as llvm
import mujoco
from numba import njit, types


def _library_path() -> str:
    found = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*")) + sorted(
        Path(mujoco.__file__).parent.glob("libmujoco*.dylib")
    )
    if not found:
        raise ImportError(f"no MuJoCo shared library beside {mujoco.__file__}")
    return str(found[0])


# The functions are declared by name and linked when a compiled function is loaded, so that numba can
# cache what calls them (a ctypes function would bake this process's addresses into the compiled code).
llvm.load_library_permanently(_library_path())
_MODEL_DATA = types.void(types.intp, types.intp)  # (const mjModel*, mjData*)
mj_step = types.ExternalFunction("mj_step", _MODEL_DATA)
mj_step1 = types.ExternalFunction("mj_step1", _MODEL_DATA)
mj_step2 = types.ExternalFunction("mj_step2", _MODEL_DATA)
mj_factorM = types.ExternalFunction("mj_factorM", _MODEL_DATA)


@njit(nogil=True, cache=True)
def steps(model_ptr, data_ptr, n):
    """``n`` calls of ``mj_step`` in one compiled loop."""
    for _ in range(n):
        mj_step(model_ptr, data_ptr)
