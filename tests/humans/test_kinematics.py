"""Forward kinematics: the point Hessian against finite differences."""

from __future__ import annotations

import numpy as np

from posture.humans import Human


def test_point_hessian_matches_finite_differences(human: Human) -> None:
    from tests.conftest import random_postures
    from tests.utils import finite_difference

    frame = "right_grip" if human.name == "full_body" else "right_fingertip"
    v = np.array([0.3, -1.2, 0.7])
    for q in random_postures(human, 3, seed=4):
        hess = human.kinematics(q).point_hessian_dot(frame, v).copy()
        fd = finite_difference(lambda x: v @ human.kinematics(x).jacobian(frame)[:3], q)
        np.testing.assert_allclose(hess, fd, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(hess, hess.T, atol=1e-12)
