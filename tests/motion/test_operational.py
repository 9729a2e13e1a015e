"""The damped kinetic-energy matrix Lambda of eq. 4 (Khatib 1986)."""

from __future__ import annotations

import numpy as np
import pytest

from posture.motion import kinetic_energy_matrix


def test_kinetic_energy_matrix():
    rng = np.random.default_rng(3)
    basis = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    well = basis @ np.diag([2.0, 1.0, 0.5]) @ basis.T
    lam, exact = kinetic_energy_matrix(well, max_condition=100.0)
    assert np.allclose(lam, np.linalg.inv(well)) and np.allclose(exact, lam)
    # A direction the end effector can hardly move in: damped, not inverted.
    near = basis @ np.diag([2.0, 1.0, 2e-5]) @ basis.T
    lam, exact = kinetic_energy_matrix(near, max_condition=100.0)
    weak = basis[:, 2]
    assert weak @ lam @ weak == pytest.approx(2e-5 / 0.02**2)
    assert weak @ exact @ weak == pytest.approx(1.0 / 2e-5)
    assert np.allclose(lam @ basis[:, 0], 0.5 * basis[:, 0])
    # Continuous at the threshold l_max / max_condition.
    at = basis @ np.diag([2.0, 1.0, 0.02]) @ basis.T
    below = basis @ np.diag([2.0, 1.0, 0.02 * (1 - 1e-9)]) @ basis.T
    assert np.allclose(kinetic_energy_matrix(at)[0], kinetic_energy_matrix(below)[0])
    lost = basis @ np.diag([2.0, 1.0, 0.0]) @ basis.T
    lam, exact = kinetic_energy_matrix(lost)
    assert np.all(np.isfinite(lam)) and abs(weak @ lam @ weak) < 1e-9
    assert abs(weak @ exact @ weak) < 1e-9
