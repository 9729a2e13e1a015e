"""Poses: fixed, moving, keyframed and tracked placements; task-file forms."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from posture.exceptions import InvalidInput
from posture.obstacles import (
    Box,
    FunctionPose,
    KeyframePose,
    LinearMotionPose,
    NEllipsoid,
    Sphere,
    StaticPose,
    as_pose,
    pose_from_spec,
)

ROTATION = pin.rpy.rpyToMatrix(0.3, -0.2, 0.7)
ORIGIN = np.array([0.1, -0.2, 0.3])
POSE = pin.SE3(ROTATION, ORIGIN)
HALF = np.array([0.3, 0.2, 0.1])


def test_moving_poses_place_the_primitive_in_time():
    moving = Box(
        half_extents=HALF, pose=LinearMotionPose(position=ORIGIN, velocity=[0.1, 0.0, -0.2])
    )
    assert moving.moving
    p = np.array([0.9, 0.1, 0.2])
    for t in (0.0, 0.5, 2.0):
        static = Box(half_extents=HALF, pose=ORIGIN + t * np.array([0.1, 0.0, -0.2]))
        assert moving.point_distance(p, t).distance == pytest.approx(
            static.point_distance(p).distance, abs=1e-15
        )
    frames = KeyframePose(
        times=[0.0, 2.0],
        positions=[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
        rotations=[np.eye(3), pin.rpy.rpyToMatrix(0.0, 0.0, 1.0)],
    )
    mid = frames.at(1.0)
    assert mid.translation == pytest.approx([0.5, 0.0, 0.0])
    assert pin.log3(mid.rotation) == pytest.approx([0.0, 0.0, 0.5])
    assert frames.at(-1.0).translation == pytest.approx([0.0, 0.0, 0.0])
    assert frames.at(5.0).translation == pytest.approx([1.0, 0.0, 0.0])
    tracked = FunctionPose(function=lambda t: pin.SE3(np.eye(3), np.array([t, 0.0, 0.0])))
    ball = Sphere(radius=0.1, pose=tracked)
    assert ball.point_distance([1.0, 0.0, 0.0], t=0.5).distance == pytest.approx(0.4)


def test_pose_specs_and_errors():
    pose = pose_from_spec({"position": [1, 2, 3], "rpy": [0.0, 0.0, math.pi / 2]})
    assert isinstance(pose, StaticPose)
    assert pose.rotation[:, 0] == pytest.approx([0.0, 1.0, 0.0])
    assert pose_from_spec({"axis": [0, 1, 0]}).rotation[:, 2] == pytest.approx([0, 1, 0])
    assert pose_from_spec({"rotation": [0, 0, 0, 1]}).rotation == pytest.approx(np.eye(3))
    keyed = pose_from_spec({"keyframes": [{"t": 0, "position": [0, 0, 0]}, {"t": 1}]})
    assert keyed.moving and keyed.at(0.5).translation == pytest.approx([0, 0, 0])
    assert isinstance(as_pose([1.0, 2.0, 3.0]), StaticPose)
    assert as_pose(np.eye(4)).position == pytest.approx([0, 0, 0])
    with pytest.raises(InvalidInput, match="pose.colour: unknown field"):
        pose_from_spec({"colour": 1})
    with pytest.raises(InvalidInput, match="pose.rpy: give only one of"):
        pose_from_spec({"rotation": [0, 0, 0, 1], "rpy": [0, 0, 0]})
    with pytest.raises(InvalidInput, match="position: expected 3 numbers"):
        pose_from_spec({"position": [1, 2]})
    with pytest.raises(InvalidInput, match="times must increase"):
        pose_from_spec({"keyframes": [{"t": 1, "position": [0, 0, 0]}, {"t": 0}]})
    with pytest.raises(InvalidInput, match="not a rotation"):
        StaticPose(rotation=2.0 * np.eye(3))
    with pytest.raises(InvalidInput, match="must be > 0"):
        Box(half_extents=[0.1, -0.1, 0.1])
    with pytest.raises(InvalidInput, match="n: expected an integer"):
        NEllipsoid(half_extents=[0.1, 0.1, 0.1], n=2.5)


# Compiled rows -----------------------------------------------------------------------------
