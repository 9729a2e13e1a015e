"""Obstacles: geometry, link distances and potentials (Khatib 1986).

- :mod:`~posture.obstacles.poses`: fixed and moving placements (section 6).
- :mod:`~posture.obstacles.primitive`: the primitive protocol, signed distances of points
  and links and their gradients (section 5, eqs. 19-20); the families in
  :mod:`~posture.obstacles.elementary` (point, sphere, half-space, plane),
  :mod:`~posture.obstacles.box` (Appendix I), :mod:`~posture.obstacles.revolution`
  (cylinder, cone: Appendices II-III), :mod:`~posture.obstacles.envelopes` (eqs. 21-22).
- :mod:`~posture.obstacles.compound`: obstacles composed of primitives (eq. 23).
- :mod:`~posture.obstacles.links` and :mod:`~posture.obstacles.body_links`: links as
  capsules between joint centres (eq. 26) and their distances over q.
- :mod:`~posture.obstacles.pairs`: every (obstacle, link, primitive) pair at once, the one
  dispatcher between the compiled kernels (:mod:`~posture.obstacles.kernels`,
  :mod:`~posture.obstacles.batch`) and the NumPy primitives.
- :mod:`~posture.obstacles.potentials`: the FIRAS cost term (eqs. 17-18) and the hard
  clearance constraint; :mod:`~posture.obstacles.symbolic`: their CasADi callbacks (imported
  on demand: it needs CasADi).
- :mod:`~posture.obstacles.spec`: ``[[obstacles]]`` task-file tables.
"""

from posture.obstacles.body_links import (
    BODY_DENSITY,
    capsule_radius,
    chain_links,
    default_links,
    human_link_names,
    human_links,
)
from posture.obstacles.box import Box
from posture.obstacles.compound import Obstacle, union
from posture.obstacles.elementary import HalfSpace, Plane, Point, Sphere
from posture.obstacles.envelopes import NCylinder, NEllipsoid
from posture.obstacles.links import Capsule, Link, LinkDistance, LinkSet, link_distance
from posture.obstacles.poses import (
    FunctionPose,
    KeyframePose,
    LinearMotionPose,
    Pose,
    StaticPose,
    as_pose,
    pose_from_spec,
)
from posture.obstacles.potentials import (
    ClearanceConstraint,
    ObstaclePotential,
    firas,
    obstacle_terms,
)
from posture.obstacles.primitive import PointDistance, Primitive, SegmentDistance
from posture.obstacles.revolution import Cone, Cylinder
from posture.obstacles.spec import (
    PRIMITIVE_KINDS,
    PRIMITIVE_SIZES,
    link_from_spec,
    obstacle_from_spec,
    obstacles_from_specs,
    primitive_from_spec,
)

__all__ = [
    "BODY_DENSITY",
    "PRIMITIVE_KINDS",
    "PRIMITIVE_SIZES",
    "Box",
    "Capsule",
    "ClearanceConstraint",
    "Cone",
    "Cylinder",
    "FunctionPose",
    "HalfSpace",
    "KeyframePose",
    "LinearMotionPose",
    "Link",
    "LinkDistance",
    "LinkSet",
    "NCylinder",
    "NEllipsoid",
    "Obstacle",
    "ObstaclePotential",
    "Plane",
    "Point",
    "PointDistance",
    "Pose",
    "Primitive",
    "SegmentDistance",
    "Sphere",
    "StaticPose",
    "as_pose",
    "capsule_radius",
    "chain_links",
    "default_links",
    "firas",
    "human_link_names",
    "human_links",
    "link_distance",
    "link_from_spec",
    "obstacle_from_spec",
    "obstacle_terms",
    "obstacles_from_specs",
    "pose_from_spec",
    "primitive_from_spec",
    "union",
]
