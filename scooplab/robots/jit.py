"""`jit`: numba's ``njit(cache=True)`` when numba is installed (a core dependency), else the plain function.

The decorated functions are written in the subset of Python numba compiles, so without numba they run as they
are, only slower. Compiled code keeps Python's floating-point semantics here (no ``fastmath``: no reassociation, no
fused multiply-add), which is what lets a compiled kernel reproduce the interpreted one bit for bit.
"""

from __future__ import annotations

try:
    import numba
except ImportError:  # pragma: no cover - numba is a core dependency; this keeps a broken install usable
    numba = None

COMPILED = numba is not None


def jit(fn):
    """Compile `fn` in nopython mode, cached on disk (``__pycache__``), or return it unchanged without numba."""
    return numba.njit(cache=True)(fn) if COMPILED else fn
