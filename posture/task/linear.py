"""Linear joint constraints (Zhao and Badler eq. 3)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class LinearConstraint:
    """A linear joint constraint a^T q = b or a^T q <= b (Zhao and Badler eq. 3).

    Attributes:
        coefficients: Joint name -> coefficient of a.
        value: b [rad or m].
        equality: ``True`` for a^T q = b, ``False`` for a^T q <= b.
    """

    coefficients: Mapping[str, float]
    value: float = 0.0
    equality: bool = True
