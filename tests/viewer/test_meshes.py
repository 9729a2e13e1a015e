"""Meshes the viewer draws."""

from __future__ import annotations

import numpy as np

from posture.viewer.meshes import envelope_mesh


def test_envelope_mesh_lies_on_the_n_ellipsoid():
    axes, exps = np.array([0.3, 0.2, 0.1]), np.array([8.0, 8.0, 8.0])
    vertices, faces = envelope_mesh(axes, exps)
    value = np.sum(np.abs(vertices / axes) ** exps, axis=1)
    np.testing.assert_allclose(value, 1.0, atol=1e-6)
    assert faces.shape[1] == 3
