"""Coalescing of goal drags: the latest pose of each dragged goal, nothing queued.

Drag events arrive faster than a solve on a slow machine. :class:`DragQueue` keeps, per goal,
only the latest requested pose (and whether a drag has ended since); the app's solver thread
takes everything pending at once, solves once and redraws, so the posture follows the mouse
without a backlog (latest wins).
"""

from __future__ import annotations

import threading
import time

import numpy as np

#: A pending move: control position (3,) [m] or None, rotation (3, 3) or None, drag ended.
Move = tuple[np.ndarray | None, np.ndarray | None, bool]


class DragQueue:
    """The pending goal moves of the viewer's solver thread (thread-safe).

    Attributes:
        dragging: Indices of the goals the user holds (their controls are not moved).
        stopped: Whether :meth:`stop` was called.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._pending: dict[int, Move] = {}
        self._busy = False
        self.dragging: set[int] = set()
        self.stopped = False

    def put(
        self, index: int, position: np.ndarray | None, rotation: np.ndarray | None, final: bool
    ) -> None:
        """Queue a move of goal ``index``, replacing its previous pending one."""
        with self._cond:
            previous = self._pending.get(index)
            self._pending[index] = (
                position,
                rotation,
                final or (previous is not None and previous[2]),
            )
            self._cond.notify()

    def take(self) -> dict[int, Move] | None:
        """Wait for moves and take them all (the queue is then busy); ``None`` once stopped."""
        with self._cond:
            while not self._pending and not self.stopped:
                self._cond.wait(0.5)
            if self.stopped:
                return None
            pending, self._pending = self._pending, {}
            self._busy = True
            return pending

    def has_more(self) -> bool:
        """Whether moves arrived since the last :meth:`take`."""
        with self._cond:
            return bool(self._pending)

    def done(self) -> None:
        """The moves taken last are solved."""
        with self._cond:
            self._busy = False

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until every queued move is solved; whether that happened in ``timeout`` [s]."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._cond:
                idle = not self._pending and not self._busy
            if idle:
                return True
            time.sleep(0.005)
        return False

    def stop(self) -> bool:
        """Stop the solver thread; whether this call stopped it (``False``: already stopped)."""
        with self._cond:
            if self.stopped:
                return False
            self.stopped = True
            self._cond.notify_all()
            return True
