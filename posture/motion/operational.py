"""Operational-space quantities of the reach motion (Khatib 1986, eqs. 4 and 17).

The kinetic-energy matrix Lambda of the end effector, damped near singular postures, and the
stiffness of the FIRAS barrier, which bounds how close to an obstacle (or a joint limit) the
barrier may stay steep at a given integration step.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt


def firas_stiffness(rho: float, rho_0: float, eta: float, rho_min: float) -> float:
    """Stiffness U'' of the FIRAS potential of eq. 17 at rho (constant below ``rho_min``).

    Args:
        rho: Distance from the margin [m] (or from a joint limit [rad or m]).
        rho_0: Influence distance; U'' is 0 beyond it.
        eta: Gain [m^4/s^2] (or [rad^3/s^2]).
        rho_min: Distance below which the potential continues quadratically.

    Returns:
        U''(max(rho, rho_min)) [1/s^2] (the potential is an acceleration field).
    """
    if rho >= rho_0:
        return 0.0
    rho = max(rho, rho_min)
    return eta * (1.0 / rho**4 + 2.0 * (1.0 / rho - 1.0 / rho_0) / rho**3)


def stable_rho_min(eta: float, rho_0: float, dt: float) -> float:
    """Smallest distance at which the barrier of eq. 17 is soft enough for step ``dt``.

    The stiffness of U = eta/2 (1/rho - 1/rho_0)^2 is
    U'' = eta (1/rho^4 + 2 (1/rho - 1/rho_0) / rho^3), decreasing in rho; semi-implicit Euler
    is stable for U'' dt^2 < 4, and this returns the rho with U'' dt^2 = 1 (0 if even
    rho_0 is stiffer; then the caller's own lower bound applies).

    Args:
        eta: Gain (of an acceleration field: [m^4/s^2], or [rad^3/s^2] for joint limits).
        rho_0: Influence distance.
        dt: Integration step [s].
    """

    def excess(rho: float) -> float:
        gap = 1.0 / rho - 1.0 / rho_0
        return eta * (1.0 / rho**4 + 2.0 * gap / rho**3) * dt * dt - 1.0

    lo, hi = 1e-9 * rho_0, rho_0
    if excess(hi) >= 0.0:
        return 0.0
    for _ in range(100):
        mid = math.sqrt(lo * hi)
        if excess(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


def kinetic_energy_matrix(
    inverse: npt.ArrayLike, max_condition: float = 200.0
) -> tuple[np.ndarray, np.ndarray]:
    """Lambda = (J A^-1 J^T)^-1 of eq. 4, damped where J A^-1 J^T is near singular.

    Near a singular posture (the straight arm) Lambda grows without bound along the
    direction the end effector can hardly move in, and so would the torques of a finite
    F* there. Eigenvalues l of J A^-1 J^T below l_max / ``max_condition`` are inverted
    with the damping of damped least squares, l / (l^2 + lambda^2), lambda^2 = l_0^2 - l^2
    (so l / l_0^2: continuous at l_0, 0 in a lost direction); elsewhere Lambda is exact.

    Args:
        inverse: J A^-1 J^T, (m, m) [1/kg].
        max_condition: Largest eigenvalue ratio inverted exactly.

    Returns:
        The damped Lambda and the exact pseudo-inverse (for the null-space projector),
        both (m, m) [kg].
    """
    values, vectors = np.linalg.eigh(np.asarray(inverse, dtype=float))
    top = float(values.max()) if values.size else 0.0
    if top <= 0.0:
        zero = np.zeros_like(vectors)
        return zero, zero
    values = np.maximum(values, 0.0)
    floor = top / max_condition
    damped = np.where(values >= floor, 1.0 / np.maximum(values, floor), values / floor**2)
    exact = np.where(values > 1e-12 * top, 1.0 / np.maximum(values, 1e-12 * top), 0.0)
    return (vectors * damped) @ vectors.T, (vectors * exact) @ vectors.T
