"""The Pinocchio joint types posture's models use: the one table every module reads."""

from __future__ import annotations

__all__ = ["AXES", "ONE_DOF_JOINTS", "PRISMATIC_JOINTS", "REVOLUTE_JOINTS"]

#: Revolute joints about a model axis, and about any axis.
REVOLUTE_JOINTS = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
#: Prismatic joints along a model axis, and along any axis.
PRISMATIC_JOINTS = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
#: The one-degree-of-freedom joints a :class:`~posture.humans.Human` may have.
ONE_DOF_JOINTS = REVOLUTE_JOINTS + PRISMATIC_JOINTS
#: Unit axis of the axis-aligned joints, by the last letter of their name.
AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
