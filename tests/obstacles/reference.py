"""Shared references of the primitive tests: a rotated pose, coal's distances, shapes."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from posture.geometry import rotation_with_z
from posture.obstacles import (
    Box,
    Cone,
    Cylinder,
    Primitive,
    Sphere,
)

ROTATION = pin.rpy.rpyToMatrix(0.3, -0.2, 0.7)
ORIGIN = np.array([0.1, -0.2, 0.3])
POSE = pin.SE3(ROTATION, ORIGIN)
HALF = np.array([0.3, 0.2, 0.1])


def coal_request() -> coal.DistanceRequest:
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-12
    return request


def coal_shape(prim: Primitive) -> tuple[coal.ShapeBase, coal.Transform3s]:
    """The coal shape and world placement of a primitive (coal's cone is centred)."""
    if isinstance(prim, Box):
        return coal.Box(*(2.0 * prim.half_extents)), coal.Transform3s(ROTATION, ORIGIN)
    if isinstance(prim, Cylinder):
        return coal.Cylinder(prim.radius, prim.length), coal.Transform3s(ROTATION, ORIGIN)
    if isinstance(prim, Cone):
        centre = ORIGIN + ROTATION @ np.array([0.0, 0.0, 0.5 * prim.height])
        return coal.Cone(prim.radius, prim.height), coal.Transform3s(ROTATION, centre)
    if isinstance(prim, Sphere):
        return coal.Sphere(prim.radius), coal.Transform3s(ROTATION, ORIGIN)
    raise AssertionError(prim)


def coal_point(prim: Primitive, p: np.ndarray) -> float:
    shape, placement = coal_shape(prim)
    result = coal.DistanceResult()
    point = coal.Transform3s(np.eye(3), np.asarray(p, dtype=float))
    return coal.distance(shape, placement, coal.Sphere(0.0), point, coal_request(), result)


def coal_capsule(prim: Primitive, a: np.ndarray, b: np.ndarray, radius: float) -> float:
    shape, placement = coal_shape(prim)
    length = float(np.linalg.norm(b - a))
    capsule = coal.Capsule(radius, length)
    where = coal.Transform3s(rotation_with_z(b - a), 0.5 * (a + b))
    result = coal.DistanceResult()
    return coal.distance(shape, placement, capsule, where, coal_request(), result)


def world(p: np.ndarray) -> np.ndarray:
    return ROTATION @ np.asarray(p, dtype=float) + ORIGIN


BOX = Box(half_extents=HALF, pose=POSE)
CYLINDER = Cylinder(radius=0.2, length=0.5, pose=POSE)
CONE = Cone(radius=0.2, height=0.5, pose=POSE)
SPHERE = Sphere(radius=0.2, pose=POSE)


def fd_point_gradient(prim: Primitive, p: np.ndarray, h: float = 1e-6) -> np.ndarray:
    grad = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        grad[i] = (prim.point_distance(p + e).distance - prim.point_distance(p - e).distance) / (
            2 * h
        )
    return grad
