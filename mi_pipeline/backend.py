"""The only place that picks a Mitsuba variant and finds libLLVM (and hands NumPy data to Dr.Jit).

Call :func:`mitsuba` to get the configured ``mitsuba`` module. The variant is, in order:
``MI_PIPELINE_VARIANT`` from the environment (or :func:`set_variant`), ``cuda_ad_rgb``
when a CUDA device works, else ``llvm_ad_rgb``. For the LLVM variant Dr.Jit needs a
libLLVM it does not crash with: Debian's LLVM 15 aborts on ``fminimum``, so we
look for the newest libLLVM >= 16 ourselves unless ``DRJIT_LIBLLVM_PATH`` is already set.
"""

from __future__ import annotations

import glob
import os
import re
import sys
from types import ModuleType
from typing import Any

_MIN_LLVM = 16
_SEARCH = (
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib",
    "/usr/local/lib",
    "/usr/lib/llvm-*/lib",
    "/opt/homebrew/opt/llvm/lib",
    "/usr/local/opt/llvm/lib",
)
_INSTALL_HINT = "no usable libLLVM (>= 16) found for Mitsuba's CPU backend: run `apt-get install libllvm19` (or set DRJIT_LIBLLVM_PATH)"

_variant: str | None = None


class BackendError(RuntimeError):
    """No working Mitsuba variant could be set up; the message says what to install."""


def find_libllvm() -> str | None:
    """Path of the newest libLLVM with major version >= 16, or None."""
    found: dict[str, int] = {}
    for d in _SEARCH:
        for path in glob.glob(os.path.join(d, "libLLVM*.so*")) + glob.glob(os.path.join(d, "libLLVM*.dylib")):
            m = re.search(r"libLLVM[-.]?(\d+)", os.path.basename(path))
            if m and int(m.group(1)) >= _MIN_LLVM and os.path.isfile(path):
                found[os.path.realpath(path)] = int(m.group(1))
    if not found:
        return None
    return max(found, key=lambda p: found[p])


def set_variant(name: str | None) -> None:
    """Force a variant (e.g. ``llvm_ad_rgb``) before the first :func:`mitsuba` call."""
    global _variant
    _variant = name


def _cuda_works() -> bool:
    try:
        import drjit as dr

        return bool(dr.has_backend(dr.JitBackend.CUDA))
    except Exception:
        return False


def mitsuba() -> ModuleType:
    """The ``mitsuba`` module with a working variant set (configured once per process)."""
    import importlib

    if "mitsuba" in sys.modules and getattr(sys.modules["mitsuba"], "variant", lambda: None)():
        return sys.modules["mitsuba"]
    want = _variant or os.environ.get("MI_PIPELINE_VARIANT")
    if want is None or want.startswith("llvm"):
        if not os.environ.get("DRJIT_LIBLLVM_PATH"):
            lib = find_libllvm()
            if lib is None and want is not None:
                raise BackendError(_INSTALL_HINT)
            if lib is not None:
                os.environ["DRJIT_LIBLLVM_PATH"] = lib
    mi = importlib.import_module("mitsuba")
    if want is None:
        want = "cuda_ad_rgb" if _cuda_works() else "llvm_ad_rgb"
        if want == "llvm_ad_rgb" and not os.environ.get("DRJIT_LIBLLVM_PATH"):
            raise BackendError(_INSTALL_HINT)
    if want not in mi.variants():
        raise BackendError(f"Mitsuba variant '{want}' is not available (have: {', '.join(mi.variants())})")
    try:
        mi.set_variant(want)
    except Exception as e:
        raise BackendError(f"could not start Mitsuba variant '{want}': {e}") from None
    return mi


def variant() -> str:
    """The active variant name (configures Mitsuba if needed)."""
    return mitsuba().variant()


def is_gpu() -> bool:
    return variant().startswith("cuda")


# Dr.Jit compiles the alignment of an input it reads directly into the kernel.
_JIT_ALIGN = 64


def jit_array(values: Any, dtype: str = "float32") -> Any:
    """A flat Dr.Jit array (``mi.Float``, ``mi.UInt32`` or ``mi.Int32`` by ``dtype``) of ``values`` (any shape, raveled).

    Dr.Jit maps a NumPy array's memory without copying and writes the alignment it finds
    (64 or 1 bytes) into every kernel that loads it: NumPy's 16-byte aligned buffers made a
    new kernel, compiled anew, for many calls of the same code. The values are copied into
    64-byte aligned memory, so all calls share one kernel.
    """
    import numpy as np

    mi = mitsuba()
    a = np.asarray(values, dtype=dtype).ravel()
    itemsize = a.dtype.itemsize
    buf = np.empty(a.size + _JIT_ALIGN // itemsize, dtype=a.dtype)
    start = (-buf.ctypes.data % _JIT_ALIGN) // itemsize
    aligned = buf[start:start + a.size]
    aligned[:] = a
    return {"float32": mi.Float, "uint32": mi.UInt32, "int32": mi.Int32}[a.dtype.name](aligned)
