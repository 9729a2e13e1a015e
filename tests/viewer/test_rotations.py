"""The viewer's one quaternion conversion (viser's wxyz)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from posture.geometry import rotation_with_z
from posture.viewer.rotations import rotation_from_wxyz, wxyz_from_rotation


def test_quaternion_conversion_is_viser_wxyz():
    r = pin.rpy.rpyToMatrix(0.3, -0.4, 1.2)
    wxyz = wxyz_from_rotation(r)
    x, y, z, w = pin.Quaternion(r).coeffs()
    np.testing.assert_allclose(wxyz, [w, x, y, z])
    np.testing.assert_allclose(rotation_from_wxyz(wxyz), r, atol=1e-12)
    np.testing.assert_allclose(rotation_with_z([0.0, 1.0, 1.0])[:, 2], [0, 2**-0.5, 2**-0.5])
