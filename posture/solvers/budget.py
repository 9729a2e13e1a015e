"""The time budget of a solve: a deadline the solvers' Python loops check between steps.

The budget is CPU time of the solving thread without numba's compiles and cache loads
(:func:`clock`): on an idle machine the wall time of a solve after the first, on a shared
one (five agents on two cores stretched wall times four- to fivefold) a budget that does
not shrink with the other processes' load, so that a status does not depend on them.
:func:`time_limit` sets the deadline of the code it wraps (the current thread's context, so
concurrent solves in threads keep their own); a solve started inside another's budget keeps
the earlier deadline. The loops that run in Python (projected Newton, the method of
multipliers, the BFGS projection method, the starts of every strategy, IPOPT's runs and
SciPy's iterations) call :func:`expired` between iterations and return their best point so
far when it is true; the fused numba kernels are bounded by their iteration caps instead
(``docs/design/projection.md``, "Statuses").
"""

from __future__ import annotations

import contextvars
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager

from posture.jit import compile_seconds

__all__ = ["clock", "expired", "remaining", "time_limit", "unlimited"]


def clock() -> float:
    """The budget's clock [s]: CPU time of the calling thread, numba's compiles left out.

    On the JIT back-end a kernel's first call compiles it (a minute or more for the
    projection method's kernels): work done once for every later solve, not by this one
    (:func:`posture.jit.compile_seconds`).
    """
    return time.thread_time() - compile_seconds()


_DEADLINE: contextvars.ContextVar[float] = contextvars.ContextVar(
    "posture_deadline", default=math.inf
)


@contextmanager
def time_limit(seconds: float, start: float | None = None) -> Iterator[float]:
    """Run the body with a deadline ``seconds`` after ``start`` (default: now).

    Args:
        seconds: The budget [s] of :func:`clock`, > 0 (``math.inf``: none beyond an
            enclosing one).
        start: :func:`clock` at which the budget began.

    Yields:
        The deadline in :func:`clock` seconds (the earlier of this one and an enclosing
        one).
    """
    begin = clock() if start is None else start
    deadline = min(_DEADLINE.get(), begin + seconds)
    token = _DEADLINE.set(deadline)
    try:
        yield deadline
    finally:
        _DEADLINE.reset(token)


@contextmanager
def unlimited() -> Iterator[None]:
    """Run the body without a deadline (a cache built once for every later solve)."""
    token = _DEADLINE.set(math.inf)
    try:
        yield
    finally:
        _DEADLINE.reset(token)


def expired() -> bool:
    """Whether the current deadline has passed."""
    deadline = _DEADLINE.get()
    return deadline != math.inf and clock() > deadline


def remaining() -> float:
    """Seconds left before the current deadline (``math.inf`` without one; may be < 0)."""
    deadline = _DEADLINE.get()
    return math.inf if deadline == math.inf else deadline - clock()
