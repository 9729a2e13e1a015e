"""The capsules of a human's segments, and of a robot's chain (Khatib 1986, eq. 26).

Human links (:func:`human_links`) follow the de Leva (1996) segments of the model
(``posture.humans.anthropometry``), between joint centres. The radius of each capsule is that of a
solid cylinder of the segment's length and mass at a uniform body density of 1.05 g/cm^3
(1050 kg/m^3): r = sqrt(m / (density pi L)). This is a simple rule, not a measured girth
(values and its limits: ``docs/design/obstacles.md``). Robots give their radii
(:func:`chain_links`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from posture.exceptions import HumanModelError, InvalidInput
from posture.humans import Human
from posture.obstacles.links import Link

#: Uniform body density of the radius rule [kg/m^3] (1.05 g/cm^3).
BODY_DENSITY = 1050.0

# name, start frame, start offset, end frame, end offset, de Leva segment. Offsets are in
# the frame's own (URDF) coordinates. Joint-centre frames of full_body: the operational
# shoulder, elbow and wrist frames and the joint frames of the hips, knees, spine and neck.
_FULL_BODY_LINKS: tuple[tuple[str, str, tuple[float, ...], str, tuple[float, ...], str], ...] = (
    # The pelvis link origin to the midpoint of the hip joints (URDF y is up).
    (
        "pelvis",
        "middle_pelvis",
        (0.0, 0.0, 0.0),
        "middle_pelvis",
        (0.023, -0.1, 0.0),
        "lower_trunk",
    ),
    ("abdomen", "middle_lumbar_Z", (), "middle_thoracic_Z", (), "mid_trunk"),
    ("thorax", "middle_thoracic_Z", (), "middle_cervical_Z", (), "upper_trunk"),
    ("head", "middle_cervical_Z", (), "head_top", (), "head"),
    *(
        row
        for side in ("right", "left")
        for row in (
            (f"{side}_upper_arm", f"{side}_shoulder", (), f"{side}_elbow", (), "upper_arm"),
            (f"{side}_forearm", f"{side}_elbow", (), f"{side}_wrist", (), "forearm"),
            (f"{side}_hand", f"{side}_wrist", (), f"{side}_fingertip", (), "hand"),
            (f"{side}_thigh", f"{side}_hip_Z", (), f"{side}_knee_Z", (), "thigh"),
            (f"{side}_shank", f"{side}_knee_Z", (), f"{side}_ankle_Z", (), "shank"),
        )
    ),
)


def capsule_radius(mass: float, length: float, density: float = BODY_DENSITY) -> float:
    """Radius of a solid cylinder of given mass [kg], length [m] and density [kg/m^3] [m]."""
    if mass <= 0.0 or length <= 0.0 or density <= 0.0:
        raise InvalidInput(
            f"capsule_radius: mass ({mass:g}), length ({length:g}) and density "
            f"({density:g}) must be > 0"
        )
    return math.sqrt(mass / (density * math.pi * length))


def human_link_names() -> tuple[str, ...]:
    """Names of the links :func:`human_links` defines for ``full_body``."""
    return tuple(row[0] for row in _FULL_BODY_LINKS)


def human_links(
    human: Human,
    names: Sequence[str] | None = None,
    density: float = BODY_DENSITY,
) -> tuple[Link, ...]:
    """The segments of a ``full_body``-type human as capsules between joint centres.

    Radii: r = sqrt(m / (density pi L)), m the de Leva (1996) segment mass of the human's
    body (:attr:`Human.body`: its stature, mass and sex), L the link's length at the
    neutral posture. The feet and the shoulder girdle (clavicles) have no link.

    Args:
        human: A human with the frames of ``full_body`` (scaled or not).
        names: Links to include (default all, :func:`human_link_names`).
        density: Body density [kg/m^3].

    Returns:
        The links, in the order of ``names``.

    Raises:
        HumanModelError: The human has no anthropometric body or lacks the frames.
        InvalidInput: An unknown link name (with the valid names).
    """
    from posture.humans.anthropometry import segment_mass

    table = {row[0]: row for row in _FULL_BODY_LINKS}
    wanted = tuple(table) if names is None else tuple(names)
    for name in wanted:
        if name not in table:
            raise InvalidInput(
                f"links: unknown human link '{name}'; valid links: {', '.join(table)}"
            )
    if human.body is None:
        raise HumanModelError(
            f"human '{human.name}' has no anthropometric body (stature, mass, sex), so link "
            "radii cannot come from de Leva's masses; give the links with chain_links(...)"
        )
    missing = sorted(
        {frame for name in wanted for frame in (table[name][1], table[name][3])}
        - set(human.frame_names)
    )
    if missing:
        raise HumanModelError(
            f"human '{human.name}' lacks the frames {', '.join(missing)} of the full_body "
            "links; give its links with chain_links(...) or Link(...)"
        )
    kin = _neutral_points(human)
    links = []
    for name in wanted:
        _, start, start_off, end, end_off, segment = table[name]
        a = _offset(start_off)
        b = _offset(end_off)
        length = float(np.linalg.norm(kin(end, b) - kin(start, a)))
        radius = capsule_radius(segment_mass(segment, human.body), length, density)
        links.append(Link(name, start, end, radius, a, b, segment))
    return tuple(links)


def _offset(values: tuple[float, ...]) -> np.ndarray:
    return np.array(values, dtype=float) if values else np.zeros(3)


def _neutral_points(human: Human) -> Callable[[str, np.ndarray], np.ndarray]:
    """Position of a point fixed in a frame at the neutral posture, as a function."""
    import pinocchio as pin

    data = human.model.createData()
    pin.framesForwardKinematics(human.model, data, human.neutral)

    def point(frame: str, offset: np.ndarray) -> np.ndarray:
        placement = data.oMf[human.frame_id(frame)]
        return placement.translation + placement.rotation @ offset

    return point


def chain_links(
    human: Human,
    frames: Sequence[str],
    radius: float | Sequence[float],
    names: Sequence[str] | None = None,
) -> tuple[Link, ...]:
    """Capsules between consecutive frames of a chain (a robot arm, a custom model).

    Args:
        human: The model (for frame checks).
        frames: Frames of the joint centres, base first, at least two.
        radius: One radius for every link, or one per link [m].
        names: Link names (default ``"<start>-<end>"``).

    Returns:
        ``len(frames) - 1`` links.

    Raises:
        InvalidInput: Too few frames or a count mismatch.
        FrameNotFound: An unknown frame.
    """
    frames = tuple(frames)
    if len(frames) < 2:
        raise InvalidInput("frames: a chain needs at least two frames")
    for frame in frames:
        human.frame_id(frame)
    count = len(frames) - 1
    radii = [float(radius)] * count if np.isscalar(radius) else [float(r) for r in radius]  # type: ignore[arg-type]
    if len(radii) != count:
        raise InvalidInput(f"radius: expected 1 or {count} radii, got {len(radii)}")
    labels = (
        [f"{a}-{b}" for a, b in zip(frames[:-1], frames[1:], strict=True)]
        if names is None
        else list(names)
    )
    if len(labels) != count:
        raise InvalidInput(f"names: expected {count} link names, got {len(labels)}")
    return tuple(Link(labels[i], frames[i], frames[i + 1], radii[i]) for i in range(count))


def default_links(human: Human) -> tuple[Link, ...]:
    """The links used when none are given: :func:`human_links` of a full_body-type human.

    Raises:
        HumanModelError: For models without the full_body frames or a body.
    """
    return human_links(human)


__all__ = [
    "BODY_DENSITY",
    "capsule_radius",
    "chain_links",
    "default_links",
    "human_link_names",
    "human_links",
]
