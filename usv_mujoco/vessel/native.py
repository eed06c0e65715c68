"""MuJoCo's C ``mj_step`` for compiled kernels: a whole control step runs without Python.

The Python bindings hand out the addresses of their ``mjModel`` and ``mjData`` (``_address``).
This module finds the MuJoCo library those bindings loaded, registers its ``mj_step`` with
LLVM under its own name, and declares it to numba as an external C function, so that an
``@njit`` kernel calls ``mj_step(model_address, data_address)`` directly. The symbol is bound by
name when a kernel is compiled or loaded from numba's cache, so cached kernels stay valid in a
new process (a ctypes pointer would be frozen into the cache as a number).

MuJoCo's stage timers (``MjData.timer``) are off in a process that imports this module
(`mujoco_timers`): the Python bindings time every stage of every ``mj_step`` with the system
clock, some 30 clock reads a step (`benchmarks/physics.py` times a bare loop both ways);
MuJoCo's C library ships with them off.

numba's cache checks only the source file of the kernel it holds, not the kernels it calls
from other modules; `refresh_cache` (run on import) drops the package's cached kernels when any
of its kernel modules changed since they were cached, so an edited callee is never run stale.
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys
from pathlib import Path

import llvmlite.binding as llvm
import mujoco
import numpy as np
from numba import types

_PATTERNS = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")
"""The MuJoCo library's file name on Linux, macOS and Windows."""


def _library() -> ctypes.CDLL:
    folder = os.path.dirname(mujoco.__file__)
    found = sorted(path for pattern in _PATTERNS
                   for path in glob.glob(os.path.join(folder, pattern)))
    if not found:
        raise ImportError(f"no MuJoCo library ({', '.join(_PATTERNS)}) in {folder}")
    return ctypes.CDLL(found[0])


_PACKAGE = Path(__file__).resolve().parents[1]
_KERNEL_LAYERS = ("vessel", "world", "suite")
"""The package's folders whose modules hold compiled kernels."""


def refresh_cache(package: Path = _PACKAGE) -> None:
    """Drop the numba cache indexes in the kernel folders' ``__pycache__`` when a kernel module
    changed (size or time) since the cache was stamped, then stamp it; numba recompiles what it
    no longer finds. A no-op for an installed package, whose sources do not change."""
    sources = sorted(path for layer in _KERNEL_LAYERS for path in (package / layer).glob("*.py"))
    stamp = ";".join(f"{p.name}:{p.stat().st_size}:{p.stat().st_mtime_ns}" for p in sources)
    stamp_file = package / "vessel" / "__pycache__" / "kernel-sources.stamp"
    try:
        if stamp_file.read_text() == stamp:
            return
    except OSError:
        pass
    try:
        for layer in _KERNEL_LAYERS:
            for index in (package / layer / "__pycache__").glob("*.nbi"):
                index.unlink(missing_ok=True)
        stamp_file.parent.mkdir(exist_ok=True)
        partial = stamp_file.with_name(f"{stamp_file.name}.{os.getpid()}")
        partial.write_text(stamp)
        os.replace(partial, stamp_file)
    except OSError:  # a read-only installation: numba caches elsewhere, or not at all
        pass


def c_function(name: str, address: int, signature) -> types.ExternalFunction:
    """The C function at ``address`` as numba's external function ``name`` of ``signature``:
    registered with LLVM under its name, so that cached kernels bind it anew in each process."""
    llvm.add_symbol(name, address)
    return types.ExternalFunction(name, signature)


_LIBRARY = _library()
_TIME_CALLBACK = ctypes.c_void_p.in_dll(_LIBRARY, "mjcb_time")
"""MuJoCo's ``mjcb_time``: the clock its stage timers read (NULL: no timing)."""


def mujoco_timers(enabled: bool) -> None:
    """Switch MuJoCo's stage timers (``MjData.timer``) on (the Python bindings' default clock)
    or off (``mjcb_time`` NULL, as MuJoCo's C library ships), for the whole process; off leaves
    a timer callback set from Python in place (``mujoco.set_mjcb_time``, dm_control's
    ``Physics.enable_profiling``). Off on import of this module. Physics results are the same
    bits either way."""
    if enabled:
        mujoco.set_mjcb_time(None)  # the bindings' default clock
    elif mujoco.get_mjcb_time() is None:  # no Python callback: the default clock or none
        _TIME_CALLBACK.value = None


refresh_cache()
mujoco_timers(False)
mj_step = c_function("mj_step", ctypes.cast(_LIBRARY.mj_step, ctypes.c_void_p).value,
                     types.void(types.uintp, types.uintp))
"""``mj_step(model_address, data_address)``: one MuJoCo step, callable from ``@njit`` code."""


def address(struct: mujoco.MjModel | mujoco.MjData) -> int:
    """The C address of a binding's ``mjModel`` or ``mjData``, for `mj_step`."""
    return int(struct._address)


_announced = False


def announce_compilation(kernel) -> None:
    """Say on stderr, once per process, that the kernels are about to be compiled, when numba's
    cache holds no compiled copy of ``kernel`` (an ``@njit(cache=True)`` function): the first
    run on a machine compiles for 15 to 45 s, later runs load the cache. Only to a terminal:
    what scripts and tests read on stderr stays as it is."""
    global _announced
    if _announced or kernel.signatures or not sys.stderr.isatty():
        return
    _announced = True
    index = getattr(getattr(getattr(kernel, "_cache", None), "_cache_file", None),
                    "_index_path", None)
    if index is not None and not Path(index).exists():
        print(f"usv-mujoco: compiling the simulator's kernels for this machine (once, 15 to 45 "
              f"s; numba caches them in {Path(index).parent})", file=sys.stderr)


def kernel_record(dtype: np.dtype, **fields) -> np.ndarray:
    """A read-only (1,) record of ``dtype`` for the kernels, filled by field name; ValueError
    naming the fields missing or unknown."""
    names = set(dtype.names)
    missing, unknown = sorted(names - set(fields)), sorted(set(fields) - names)
    if missing or unknown:
        raise ValueError(f"a record of {list(dtype.names)} needs every field once; missing "
                         f"{missing}, unknown {unknown}")
    record = np.zeros(1, dtype)
    for name, value in fields.items():
        record[name] = value
    record.flags.writeable = False
    return record


class Specialized:
    """A compiled kernel called straight through the specialization its first call chose.

    numba types every argument on every call (nested records and arrays cost tens of
    microseconds); a caller whose arguments keep their types from call to call (the same
    records and arrays, or new ones of the same dtype, dimensions and layout) skips that by
    holding one of these per call site. Copies start untyped (a copy's arrays may differ in
    whether they are writeable, which is part of their type).
    """

    def __init__(self, kernel) -> None:
        self.kernel = kernel
        self._entry = None

    def __call__(self, *args):
        if self._entry is not None:
            return self._entry(*args)
        result = self.kernel(*args)
        signature = tuple(self.kernel.typeof_pyval(arg) for arg in args)
        self._entry = self.kernel.overloads[signature].entry_point
        return result

    def __reduce__(self):
        return Specialized, (self.kernel,)
