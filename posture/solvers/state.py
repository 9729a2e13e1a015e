"""Solver workspaces off :class:`~posture.humans.Human`: per thread, or shared and immutable.

Solves of one loaded human may run in several threads at once. What a solve writes lives
per thread (the kernels' work buffers; Pinocchio ``Data`` is per thread in
:mod:`posture.workspace`); what solves share is built once and never changed afterwards (the
fused task structures, their kinematic chains), kept in a lock-protected cache. The NumPy
solves hold :func:`evaluation_lock` of their human (their goal, cost and obstacle objects
are not known to be thread-safe).
"""

from __future__ import annotations

import threading
import weakref
from collections.abc import Callable, Hashable
from typing import Any

_local = threading.local()


def thread_buffers(key: Hashable, make: Callable[[], Any]) -> Any:
    """This thread's work buffers for ``key`` (e.g. array shapes), made by ``make()`` once."""
    store = getattr(_local, "buffers", None)
    if store is None:
        store = _local.buffers = {}
    buffers = store.get(key)
    if buffers is None:
        buffers = store[key] = make()
    return buffers


class SharedCache:
    """Per-human entries that solves share; an entry is never changed once stored.

    Keys are the solvers' own tuples, their first item a kind (``"fused"``, ``"chains"``).
    Past ``limit`` entries of one human, the oldest half of the stored kind goes.
    """

    def __init__(self, limit: int = 64):
        self._lock = threading.Lock()
        self._entries: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
        self._limit = limit

    def get(self, owner: object, key: tuple) -> Any:
        """The entry of ``key`` for ``owner`` (a human), or None."""
        with self._lock:
            entries = self._entries.get(owner)
            return None if entries is None else entries.get(key)

    def put(self, owner: object, key: tuple, value: Any) -> None:
        """Store an entry (immutable from now on); a concurrent equal entry may win."""
        with self._lock:
            entries = self._entries.setdefault(owner, {})
            if len(entries) > self._limit:
                for stale in [k for k in entries if k[0] == key[0]][: self._limit // 2]:
                    del entries[stale]
            entries[key] = value


#: Fused task structures and their kinematic chains
#: (:func:`~posture.solvers.projection.merit.compile_task`).
STRUCTURES = SharedCache()

_evaluation_locks: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_evaluation_guard = threading.Lock()


def evaluation_lock(human: object) -> threading.RLock:
    """The (re-entrant) lock of a human's NumPy evaluations, which share ``human.data``."""
    with _evaluation_guard:
        lock = _evaluation_locks.get(human)
        if lock is None:
            lock = _evaluation_locks[human] = threading.RLock()
        return lock


__all__ = ["STRUCTURES", "SharedCache", "evaluation_lock", "thread_buffers"]
