"""Per-thread state of the IPOPT solves: the NLP cache and the thread's twin of a human.

A compiled NLP (:class:`~posture.solvers.ipopt.nlp.TaskNLP`) holds its IPOPT solvers'
memory, its obstacle callbacks bound to one task and its iterate monitor, so it serves
one solve at a time; a :class:`~posture.humans.Human` holds the Pinocchio ``Data`` its
:class:`~posture.humans.Kinematics` and the compiled predictor write into. Both are
therefore kept per thread, in :data:`_LOCAL`: the NLPs in a bounded dictionary keyed by
(human fingerprint, task structure), and, per human, a twin that shares the model and
every read-only array but has its own ``Data`` and solver caches (:func:`thread_task`).
Threads solving on one human then run side by side and give the serial results.
"""

from __future__ import annotations

import copy
import threading
import weakref
from typing import Any

import pinocchio as pin

from posture.solvers.ipopt.compilation import model_fingerprint
from posture.task import Task

__all__ = ["MAX_NLPS", "human_fingerprint", "thread_nlps", "thread_task"]

#: NLPs a thread keeps; the least recently built of more is dropped.
MAX_NLPS = 64

# Per-human attributes a twin must not share: caches of per-model solver work buffers.
_UNSHARED_CACHES = ("solver_cache",)


class _ThreadState(threading.local):
    """What one thread keeps (``threading.local``: each thread sees its own)."""

    def __init__(self) -> None:
        self.nlps: dict[tuple, Any] = {}
        self.fingerprints: weakref.WeakKeyDictionary[Any, str] = weakref.WeakKeyDictionary()
        self.humans: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()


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


def _thread_human(human: Any) -> Any:
    """This thread's twin of ``human``: the same model, its own Pinocchio data and caches."""
    humans = _LOCAL.humans
    twin = humans.get(human)
    if twin is None:
        twin = copy.copy(human)
        state = vars(twin)
        for name, value in list(state.items()):
            if isinstance(value, pin.Data):
                state[name] = human.model.createData()
            elif name in _UNSHARED_CACHES:
                del state[name]  # a cached_property: built again for the twin
            elif isinstance(value, type(threading.RLock())):
                state[name] = threading.RLock()
        humans[human] = twin
    return twin


def thread_task(task: Task) -> Task:
    """``task`` evaluated with this thread's twin of its human (a shallow copy).

    Goals, bound costs, obstacles and constraints are shared; only ``task.human`` is the
    twin, so :meth:`Task.evaluate` and the compiled predictor write into this thread's
    Pinocchio data.
    """
    twin = object.__new__(type(task))  # copy.copy, without its reduce protocol (~4x)
    vars(twin).update(vars(task))
    object.__setattr__(twin, "human", _thread_human(task.human))
    return twin
