"""Compiled forms: the shapes of term the projection method's fused kernels evaluate.

A term that can be written as one of these returns it from ``compiled_form()``; a task whose
goals and cost terms all have one (and no obstacles or linear constraints) runs on the fused,
compiled path of the projection method. The kernels read only these arrays, never a term's
private fields.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FramePoint:
    """A goal that brings the origin of a frame to a point: residual p_frame(q) - target.

    Attributes:
        frame: Frame name of the human.
        target: Target point in the world frame, (3,) [m].
    """

    frame: str
    target: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "target", np.asarray(self.target, dtype=float).reshape(3))


@dataclass(frozen=True)
class JointQuadratic:
    """A cost sum_i w_i(d_i) d_i^2 with d = q - centre, w_i = below_i if d_i < 0 else above_i.

    Unweighted (the solver multiplies by the term's weight); arrays over all joints of the
    human, (nq,), in joint order.

    Attributes:
        centre: Reference posture, (nq,) [rad or m].
        below: Weights of joints below the centre, (nq,), >= 0.
        above: Weights of joints above the centre, (nq,), >= 0.
    """

    centre: np.ndarray
    below: np.ndarray
    above: np.ndarray

    def __post_init__(self) -> None:
        for name in ("centre", "below", "above"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))


@dataclass(frozen=True)
class SegmentClearances:
    """Hard clearances between capsules on the body and placed primitives, P rows.

    Row r keeps the capsule of radius ``radius[r]`` around the segment from point
    ``start[r]`` to point ``end[r]`` at least ``margin[r]`` from a primitive:
    g_r = (margin_r - d_r) / tolerance_r <= 0. The points are fixed in frames of the human
    (``frames``, ``offsets``); each primitive is given by the obstacle kernels' code and
    size parameters (:func:`posture.obstacles.batch.kernel_code`) and its world placement.

    Attributes:
        frames: Frame name of each point, (L,).
        offsets: Each point in its frame's coordinates, (L, 3) [m].
        start: Index of each row's m1 in the points, (P,).
        end: Index of each row's m2 in the points, (P,).
        code: Kernel code of each row's primitive, (P,).
        parameters: Size parameters of each row's primitive, (P, 3) [m].
        rotation: World axes of each row's primitive frame, (P, 3, 3).
        origin: World origin of each row's primitive frame, (P, 3) [m].
        radius: Capsule radius of each row, (P,) [m].
        margin: Clearance to keep, (P,) [m].
        tolerance: Distance that counts as one unit of g, (P,) [m].
    """

    frames: tuple[str, ...]
    offsets: np.ndarray
    start: np.ndarray
    end: np.ndarray
    code: np.ndarray
    parameters: np.ndarray
    rotation: np.ndarray
    origin: np.ndarray
    radius: np.ndarray
    margin: np.ndarray
    tolerance: np.ndarray

    def __post_init__(self) -> None:
        for name in ("start", "end", "code"):
            object.__setattr__(
                self, name, np.ascontiguousarray(getattr(self, name), dtype=np.int64)
            )
        shapes = {
            "offsets": (-1, 3),
            "parameters": (-1, 3),
            "rotation": (-1, 3, 3),
            "origin": (-1, 3),
            "radius": (-1,),
            "margin": (-1,),
            "tolerance": (-1,),
        }
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name), dtype=float).reshape(shape)
            object.__setattr__(self, name, np.ascontiguousarray(value))
