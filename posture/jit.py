"""Compiled kernels: numba's ``njit`` with the project's settings.

Solvers and distance queries compile their inner loops (small dense arrays, where Python and
NumPy call overhead dominates the arithmetic) with numba; machine code is cached on disk
next to the modules. The kernels take arrays and tuples of arrays only, so they release the
GIL (``nogil``): threads solving on one loaded human run them concurrently.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency
    numba = None


def jit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.njit(cache=True, nogil=True, error_model="numpy")`` of fn."""
    if numba is None:  # pragma: no cover
        return fn
    return numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")(fn)


__all__ = ["jit", "numba"]
