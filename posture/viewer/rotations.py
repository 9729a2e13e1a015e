"""Rotations between posture and viser: the one quaternion conversion of the viewer.

posture uses rotation matrices (columns = frame axes) and [x, y, z, w] quaternions
(``docs/conventions.md``); viser uses [w, x, y, z] quaternions. Every viewer module converts
through :func:`wxyz_from_rotation` / :func:`rotation_from_wxyz`.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin


def wxyz_from_rotation(rotation: npt.ArrayLike) -> np.ndarray:
    """Viser's quaternion [w, x, y, z] of a rotation matrix (columns = frame axes), (4,)."""
    x, y, z, w = pin.Quaternion(np.asarray(rotation, dtype=float)).normalized().coeffs()
    return np.array([w, x, y, z])


def rotation_from_wxyz(wxyz: npt.ArrayLike) -> np.ndarray:
    """Rotation matrix (3, 3) of a viser quaternion [w, x, y, z]."""
    w, x, y, z = (float(v) for v in np.asarray(wxyz, dtype=float).reshape(4))
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
