"""Typed, frozen solver options built from a mapping (a task's ``[solver]`` table, kwargs).

Each method's options are a frozen dataclass deriving from :class:`SolverOptions`; its
fields declare their checks in the field metadata (:func:`integer`, :func:`number`,
:func:`choice`). :meth:`SolverOptions.from_mapping` rejects unknown names and values of the
wrong type (no ``bool`` or ``str`` as a number) with an :class:`~posture.exceptions.InvalidInput`
naming the field path, the value and what is valid.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

from posture.exceptions import InvalidInput

T = TypeVar("T", bound="SolverOptions")

#: Default ``time_limit`` of a ``projection`` solve [s of CPU time]: its slowest catalogue
#: solve takes 1.2 s, the first of a process (loading kernels), 0.25 s after
#: (``docs/design/projection.md``, "Statuses").
TIME_LIMIT = 2.0
#: Default ``time_limit`` of the reference solvers, ``ipopt``, ``slsqp`` and ``lbfgsb`` [s of
#: CPU time]: their slowest catalogue solves take 2.1-2.3 s.
PEER_TIME_LIMIT = 10.0

#: A field check: (value, field path) -> the checked value, or raises InvalidInput.
Check = Callable[[Any, str], Any]


def integer(default: int, minimum: int | None = None) -> Any:
    """A field holding an int (not a bool) >= ``minimum``."""

    def check(value: Any, path: str) -> int:
        if type(value) is not int and (
            isinstance(value, bool) or not isinstance(value, numbers.Integral)
        ):
            raise InvalidInput(f"{path}: {value!r} is not an integer")
        if minimum is not None and value < minimum:
            raise InvalidInput(f"{path}: {value!r} is below the minimum {minimum}")
        return int(value)

    return dataclasses.field(default=default, metadata={"check": check})


def number(default: float, positive: bool = False) -> Any:
    """A field holding a finite real (int or float, not a bool); > 0 if ``positive``."""

    def check(value: Any, path: str) -> float:
        if type(value) is not float and (
            isinstance(value, bool) or not isinstance(value, numbers.Real)
        ):
            raise InvalidInput(f"{path}: {value!r} is not a number")
        value = float(value)
        if not math.isfinite(value) or (positive and not value > 0.0):
            raise InvalidInput(
                f"{path}: {value!r} is not a finite number" + (" > 0" if positive else "")
            )
        return value

    return dataclasses.field(default=default, metadata={"check": check})


def choice(default: str, choices: tuple[str, ...]) -> Any:
    """A field holding one of ``choices``."""

    def check(value: Any, path: str) -> str:
        if not isinstance(value, str) or value not in choices:
            raise InvalidInput(f"{path}: {value!r} is not one of {', '.join(choices)}")
        return value

    return dataclasses.field(default=default, metadata={"check": check, "choices": choices})


@dataclasses.dataclass(frozen=True)
class SolverOptions:
    """Base of the per-method option sets: ``cls(**fields)`` checks every field too."""

    def __post_init__(self) -> None:
        for name, check in self._checks():
            object.__setattr__(self, name, check(getattr(self, name), name))

    @classmethod
    def _checks(cls) -> tuple[tuple[str, Check], ...]:
        """(name, check) of every checked field, computed once per class."""
        checks = cls.__dict__.get("_checks_cache")
        if checks is None:
            checks = tuple(
                (f.name, f.metadata["check"])
                for f in dataclasses.fields(cls)
                if "check" in f.metadata
            )
            cls._checks_cache = checks  # type: ignore[attr-defined]
        return checks

    @classmethod
    def names(cls) -> frozenset[str]:
        """The option names."""
        names = cls.__dict__.get("_names_cache")
        if names is None:
            names = frozenset(f.name for f in dataclasses.fields(cls))
            cls._names_cache = names  # type: ignore[attr-defined]
        return names

    @classmethod
    def from_mapping(cls: type[T], values: Mapping[str, Any], field: str = "options") -> T:
        """Options from a mapping of names to values; ``field`` is its path in messages.

        Raises:
            InvalidInput: An unknown name, or a value of the wrong type or range (the
                message names ``field.name``, the value and what is valid).
        """
        try:  # frozen options: equal mappings give one shared object
            # The types too: True == 1 == 1.0 would share a key.
            key = (field, tuple((k, type(v), v) for k, v in values.items()))
            cached = _CACHE.get((cls, key))
        except TypeError:  # an unhashable value: checked below, never cached
            key, cached = None, None
        if cached is not None:
            return cached
        valid = cls.names()
        if not valid.issuperset(values):
            unknown = sorted(set(values) - valid)
            raise InvalidInput(
                f"{field}: unknown {', '.join(unknown)}; valid: {', '.join(sorted(valid))}"
            )
        for name, check in cls._checks():
            if name in values:
                check(values[name], f"{field}.{name}")
        options = cls(**values)
        if key is not None:
            if len(_CACHE) >= 256:
                _CACHE.clear()
            _CACHE[(cls, key)] = options
        return options


_CACHE: dict[tuple, SolverOptions] = {}


__all__ = ["PEER_TIME_LIMIT", "TIME_LIMIT", "Check", "SolverOptions", "choice", "integer", "number"]
