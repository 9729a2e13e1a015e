"""Per-thread Pinocchio data: what lets threads share one model without sharing its scratch.

Pinocchio's ``Data`` is the scratch space of every algorithm on a model; two threads writing
one ``Data`` corrupt each other's results. A :class:`ThreadData` hands each thread its own,
created on first use and kept for the thread's lifetime.
"""

from __future__ import annotations

import threading

import pinocchio as pin


class ThreadData:
    """One ``pin.Data`` of a model per thread.

    Args:
        model: The Pinocchio model (read, never modified).
    """

    def __init__(self, model: pin.Model):
        self.model = model
        self._local = threading.local()

    def get(self) -> pin.Data:
        """This thread's data of the model."""
        data = getattr(self._local, "data", None)
        if data is None:
            data = self.model.createData()
            self._local.data = data
        return data

    def __deepcopy__(self, memo: dict) -> ThreadData:
        return ThreadData(self.model)

    def __getstate__(self) -> dict:
        return {"model": self.model}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["model"])
