"""Taichi initialisation: the only place that calls `ti.init`.

Taichi falls back silently (``ti.init(arch=ti.cuda)`` without CUDA gives x64 with a warning,
``ti.gpu`` without CUDA picks Vulkan): we read back the arch obtained and refuse a requested
accelerator that was not given.
"""
from __future__ import annotations

import contextlib
import io
import sys
import weakref

import numpy as np
import taichi as ti

from taichi_sph.errors import BackendError

ARCHES = {
    "cpu": ti.cpu,
    "gpu": ti.gpu,
    "cuda": ti.cuda,
    "vulkan": ti.vulkan,
    "metal": ti.metal,
}
_ACCEPTED = {  # which obtained arch names satisfy each request
    "cpu": {"x64", "arm64"},
    "gpu": {"cuda", "vulkan", "metal", "opengl", "amdgpu"},
    "cuda": {"cuda"},
    "vulkan": {"vulkan"},
    "metal": {"metal"},
}
PRECISIONS = {"f32": ti.f32, "f64": ti.f64}
NUMPY_FLOATS = {"f32": np.float32, "f64": np.float64}   # the host dtype of each precision

_current = None  # (arch request, precision, obtained arch name)


def init(arch: str = "cpu", precision: str = "f32", debug: bool = False, quiet: bool = True,
         cpu_threads: int | None = None) -> str:
    """Initialise Taichi (again, if arch or precision change) and return the arch obtained.

    Raises BackendError when `arch` is unknown or the machine cannot provide it. `cpu_threads`
    caps the CPU backend's threads (the processes of a decomposed run share the cores).
    """
    global _current
    if arch not in ARCHES:
        raise BackendError(f"--arch: expected one of {', '.join(ARCHES)}, got '{arch}'")
    if precision not in PRECISIONS:
        raise BackendError(f"--precision: expected f32 or f64, got '{precision}'")
    if _current is not None and _current[:2] == (arch, precision) and cpu_threads is None:
        return _current[2]
    if _current is not None:
        _detach_live_ndarrays()
    # ti.init prints "[Taichi] Starting on arch=..." on stdout: keep stdout for results
    with contextlib.redirect_stdout(io.StringIO() if quiet else sys.stderr):
        ti.init(arch=ARCHES[arch], default_fp=PRECISIONS[precision], default_ip=ti.i32,
                debug=debug, log_level=ti.WARN if quiet else ti.INFO,
                offline_cache=True,
                **({"cpu_max_num_threads": int(cpu_threads)} if cpu_threads else {}))
    obtained = obtained_arch()
    if obtained not in _ACCEPTED[arch]:
        _current = None
        raise BackendError(
            f"--arch {arch}: not available on this machine (Taichi gave '{obtained}' instead); "
            f"use --arch cpu or run on a machine with a {arch} device")
    if precision == "f64" and obtained in {"vulkan", "metal"}:
        # lavapipe and Metal have no fp64 support in Taichi
        _current = None
        raise BackendError(f"--precision f64 is not supported on arch '{obtained}'; use f32")
    _current = (arch, precision, obtained)
    return obtained


_live_ndarrays = weakref.WeakSet()  # every ndarray made through `ndarray()` that is still alive


def ndarray(dtype, shape):
    """Allocate a Taichi ndarray on the current program, remembered so that a later re-init
    can detach it (see `_detach_live_ndarrays`). All of taichi_sph allocates through here."""
    array = ti.ndarray(dtype, shape)
    _live_ndarrays.add(array)
    return array


class _DetachedNdarray:
    """Stand-in class for an ndarray whose Taichi program has been torn down."""

    def __del__(self):
        pass


def _detach_live_ndarrays():
    """Make the ndarrays of the program about to be replaced forget it.

    Taichi 1.7.4's scalar ndarray calls ``delete_ndarray(self.arr)`` on whatever program is
    current when Python collects it. An ndarray of the old program collected after `ti.init`
    hands the new program a dangling pointer, which can equal the address of a new ndarray and
    free it: kernels then fail with "RuntimeError: argument not found" at random. Detached
    arrays keep their Python attributes but their destructor does nothing (the old program
    frees their memory itself).
    """
    for array in list(_live_ndarrays):
        array.__class__ = type("Detached" + type(array).__name__,
                               (_DetachedNdarray, type(array)), {})
    _live_ndarrays.clear()


def obtained_arch() -> str:
    """Name of the arch Taichi is actually running on ('x64', 'cuda', 'vulkan', ...)."""
    return ti.lang.impl.current_cfg().arch.name


def current_precision() -> str:
    if _current is None:
        raise RuntimeError("taichi_sph.solver.runtime.init() has not been called")
    return _current[1]


def is_initialised() -> bool:
    return _current is not None


def float_dtype(precision: str | None = None):
    """The NumPy float type of `precision` (default: the current runtime's)."""
    return NUMPY_FLOATS[precision or current_precision()]


def upload(array):
    """A float ndarray of the current precision holding the host `array` (tables, parameters)."""
    nd = ndarray(float, np.shape(array))
    nd.from_numpy(np.ascontiguousarray(array, dtype=float_dtype()))
    return nd
