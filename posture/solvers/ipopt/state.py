"""Per-thread state of the IPOPT solves: the NLP cache.

A compiled NLP (:class:`~posture.solvers.ipopt.nlp.TaskNLP`) holds its IPOPT solvers'
memory, its obstacle callbacks bound to one task and its iterate monitor, so it serves
one solve at a time: NLPs are kept per thread, in a bounded dictionary keyed by (human
fingerprint, task structure). The human's Pinocchio data is per thread already
(:class:`posture.workspace.ThreadData`), so threads solving on one human run side by side
and give the serial results.
"""

from __future__ import annotations

import threading
import weakref
from typing import Any

from posture.solvers.ipopt.compilation import model_fingerprint

__all__ = ["MAX_NLPS", "human_fingerprint", "thread_nlps"]

#: NLPs a thread keeps; the least recently built of more is dropped.
MAX_NLPS = 64


class _ThreadState(threading.local):
    """What one thread keeps (``threading.local``: each thread sees its own)."""

    def __init__(self) -> None:
        self.nlps: dict[tuple, Any] = {}
        self.fingerprints: weakref.WeakKeyDictionary[Any, str] = weakref.WeakKeyDictionary()


_LOCAL = _ThreadState()


def thread_nlps() -> dict[tuple, Any]:
    """This thread's NLP cache, (human fingerprint, task structure) -> TaskNLP."""
    return _LOCAL.nlps


def human_fingerprint(human: Any) -> str:
    """:func:`~posture.solvers.ipopt.compilation.model_fingerprint` of a human's model, memoised."""
    fingerprints = _LOCAL.fingerprints
    fingerprint = fingerprints.get(human)
    if fingerprint is None:
        fingerprint = fingerprints[human] = model_fingerprint(human.model)
    return fingerprint
