"""Triangle meshes the viewer draws: cylinders, spheres and n-ellipsoid envelopes.

Each function returns ``(vertices, faces)``: (V, 3) vertex positions [m] in the shape's own
frame and (F, 3) vertex indices, ready for ``scene.add_mesh_simple``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def unit_cylinder(radius: float, sections: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder of ``radius`` from z = 0 to z = 1, (V, 3) vertices, (F, 3) faces."""
    import trimesh

    mesh = trimesh.creation.cylinder(radius=radius, height=1.0, sections=sections)
    return np.asarray(mesh.vertices) + [0.0, 0.0, 0.5], np.asarray(mesh.faces)


def sphere_mesh(radius: float, subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """An icosphere, (V, 3) vertices, (F, 3) faces."""
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def envelope_mesh(
    axes: npt.ArrayLike, exponents: npt.ArrayLike, subdivisions: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """The surface sum_i |x_i / a_i|^(e_i) = 1 (Khatib eqs. 21-22) as a mesh.

    Each vertex of a unit icosphere is moved along its direction u to the radius t with
    sum_i (t |u_i| / a_i)^(e_i) = 1 (monotone in t: bisection).
    """
    a = np.asarray(axes, dtype=float)
    e = np.asarray(exponents, dtype=float)
    u, faces = sphere_mesh(1.0, subdivisions)
    lo = np.zeros(len(u))
    hi = np.full(len(u), float(np.linalg.norm(a)) * 2.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        inside = np.sum((mid[:, None] * np.abs(u) / a) ** e, axis=1) <= 1.0
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    return u * lo[:, None], faces
