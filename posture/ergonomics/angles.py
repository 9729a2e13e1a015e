"""Body angles for ergonomic scoring, computed geometrically from segment frames.

RULA, REBA and OWAS score postures by body angles an observer reads off a photograph: the
upper arm's flexion relative to the trunk, the trunk's inclination from the vertical, the
neck's flexion relative to the trunk, and so on. A kinematic model's joint values are not
those angles (a shoulder made of three revolute joints has no "flexion" coordinate once the
arm is abducted, and other models order their joints differently), so this module measures
them from the world positions and rotations of the body segments, as a motion-capture
system does. Each model declares which of its frames are the segments and joint centres
(:class:`BodyFrames`; :data:`BODY_FRAMES` holds the catalogue's mappings).

Anatomical frames follow the static-calibration practice of motion capture: at the model's
reference posture (its neutral, upright standing with the arms hanging) every segment's
anatomical axes are x forward, y left, z up, with "up" the world vertical and "forward"
perpendicular to the line between the shoulders. A segment's anatomical frame at posture q
is its frame rotation R_s(q) times the constant offset C_s = R_s(q_ref)^T B_ref fixed at the
reference, so every angle below is zero at the reference posture (except the wrist twist,
measured from the forearm's mid-range, of a model whose reference has the palms forward)
and none depends on where the model stands or which way it faces (the offsets move with
the model).

Every angle is in radians; positive directions are listed in :class:`ArmAngles` and the
other result classes, and illustrated in ``docs/ergonomics.md``.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from posture.exceptions import HumanModelError, InvalidInput
from posture.humans import Human

_Z = np.array([0.0, 0.0, 1.0])
_DOWN = np.array([0.0, 0.0, -1.0])


# Mapping of a model's frames to the body ------------------------------------------------------


@dataclass(frozen=True)
class ArmFrames:
    """The frames of one arm.

    Point frames are used through their origins only; segment frames through their
    rotations (any orientation: the calibration at the reference posture absorbs it).

    Attributes:
        shoulder: Point frame at the glenohumeral joint centre.
        elbow: Point frame at the elbow joint centre.
        wrist: Point frame at the wrist joint centre.
        upper_arm: Segment frame that moves with the humerus (including its axial rotation).
        lower_arm: Segment frame that moves with the forearm, including pronation and
            supination (the wrist angles are measured in it).
        hand: Segment frame that moves with the hand.
        grip: Point frame where the hand works (the palm centre); ``None`` uses the wrist.
        clavicle: Frame whose origin is the pivot of shoulder elevation (the
            sternoclavicular joint); ``None`` uses the thorax frame origin.
    """

    shoulder: str
    elbow: str
    wrist: str
    upper_arm: str
    lower_arm: str
    hand: str
    grip: str | None = None
    clavicle: str | None = None


@dataclass(frozen=True)
class LegFrames:
    """The point frames of one leg (their origins are the joint centres).

    Attributes:
        hip: Hip joint centre.
        knee: Knee joint centre.
        ankle: Ankle joint centre.
    """

    hip: str
    knee: str
    ankle: str


@dataclass(frozen=True)
class BodyFrames:
    """Which frames of a model are the body segments that ergonomic angles are read from.

    A part that is ``None`` is absent from the model; its angles are reported as ``None``
    and the scores treat it as neutral (and list it in ``assumed_neutral``).

    Attributes:
        thorax: Segment frame of the upper trunk (the thorax).
        pelvis: Segment frame of the pelvis; ``"universe"`` when the pelvis is the fixed
            base of the model.
        head: Segment frame of the head, or ``None``.
        right_arm: Frames of the right arm, or ``None``.
        left_arm: Frames of the left arm, or ``None``.
        right_leg: Frames of the right leg, or ``None``.
        left_leg: Frames of the left leg, or ``None``.
        palms: Which way the palms face at the reference posture: ``"forward"`` (the
            anatomical position: forearm fully supinated, thumbs out) or ``"medial"``
            (palms to the thighs, thumbs forward: forearm in mid-range).
        reference: The reference (calibration) posture in q order, or ``None`` for the
            model's neutral. It must be upright standing, facing the same way as the
            pelvis, with the arms hanging.
    """

    thorax: str
    pelvis: str = "universe"
    head: str | None = None
    right_arm: ArmFrames | None = None
    left_arm: ArmFrames | None = None
    right_leg: LegFrames | None = None
    left_leg: LegFrames | None = None
    palms: Literal["forward", "medial"] = "medial"
    reference: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.reference is not None:
            # A tuple of floats, so that the mapping stays hashable (it keys a cache).
            ref = np.asarray(self.reference, dtype=float).reshape(-1)
            if not np.all(np.isfinite(ref)):
                raise InvalidInput("reference: the reference posture must be finite")
            object.__setattr__(self, "reference", tuple(float(v) for v in ref))
        if self.palms not in ("forward", "medial"):
            raise InvalidInput(f"palms: '{self.palms}' is not one of: forward, medial")
        if self.right_arm is None and self.left_arm is None:
            raise InvalidInput("right_arm, left_arm: a body mapping needs at least one arm")

    def arm(self, side: str) -> ArmFrames | None:
        """The frames of the ``"right"`` or ``"left"`` arm (``None`` if absent)."""
        return self.right_arm if side == "right" else self.left_arm

    def leg(self, side: str) -> LegFrames | None:
        """The frames of the ``"right"`` or ``"left"`` leg (``None`` if absent)."""
        return self.right_leg if side == "right" else self.left_leg

    def frame_names(self) -> tuple[str, ...]:
        """Every frame name the mapping uses."""
        names = [self.thorax, self.pelvis] + ([self.head] if self.head else [])
        for part in (self.right_arm, self.left_arm, self.right_leg, self.left_leg):
            if part is not None:
                names += [v for v in asdict(part).values() if v is not None]
        return tuple(names)


def _full_body_arm(side: str) -> ArmFrames:
    return ArmFrames(
        shoulder=f"{side}_shoulder",
        elbow=f"{side}_elbow",
        wrist=f"{side}_wrist",
        upper_arm=f"{side}_upperarm",
        lower_arm=f"{side}_lowerarm",
        hand=f"{side}_hand",
        grip=f"{side}_grip",
        clavicle=f"{side}_clavicle",
    )


def _full_body_leg(side: str) -> LegFrames:
    # The thigh, shank and foot links start at the hip, knee and ankle joints.
    return LegFrames(hip=f"{side}_upperleg", knee=f"{side}_lowerleg", ankle=f"{side}_foot")


#: Body mappings of the catalogue models, keyed by ``Human.name``.
#:
#: ``full_body``: the example-robot-data hand mesh is a cupped shell whose concave side faces
#: +x at q = 0, so q = 0 is the anatomical position with the palms forward; the segments are
#: calibrated there.
#: ``iowa15``: torso and right arm only (Mi et al. 2004); the pelvis is the fixed base, the
#: neck, the legs and the left arm are absent and scored as neutral. Its header assumes the
#: palm faces the thigh at neutral.
BODY_FRAMES: dict[str, BodyFrames] = {
    "full_body": BodyFrames(
        pelvis="middle_pelvis",
        thorax="middle_thorax",
        head="middle_head",
        right_arm=_full_body_arm("right"),
        left_arm=_full_body_arm("left"),
        right_leg=_full_body_leg("right"),
        left_leg=_full_body_leg("left"),
        palms="forward",
        # Calibrated at q = 0, the anatomical position (palms forward), whatever the
        # model's neutral (which turns the forearms in, palms to the thighs).
        reference=(0.0,) * 36,
    ),
    "iowa15": BodyFrames(
        pelvis="universe",
        thorax="torso",
        right_arm=ArmFrames(
            shoulder="right_shoulder",
            elbow="right_elbow",
            wrist="right_wrist",
            upper_arm="right_elbow",  # on the q11 link: turns with the humerus
            lower_arm="right_wrist",  # on the q13 link: turns with forearm rotation
            hand="right_hand",
            grip="right_grip",
        ),
        palms="medial",
    ),
}


def body_frames(human: Human) -> BodyFrames:
    """The body mapping of a catalogue human.

    Args:
        human: The human; its ``name`` selects the mapping.

    Returns:
        The mapping from :data:`BODY_FRAMES`.

    Raises:
        HumanModelError: The model has no mapping (name the models that do, and how to give
            one).
    """
    try:
        return BODY_FRAMES[human.name]
    except KeyError:
        raise HumanModelError(
            f"human '{human.name}' has no body-frame mapping for ergonomic scores; models "
            f"with one: {', '.join(sorted(BODY_FRAMES))}. Pass frames=BodyFrames(...) "
            "naming its thorax, pelvis, head, arm and leg frames "
            "(posture.ergonomics.angles.BodyFrames)"
        ) from None


# Results ----------------------------------------------------------------------------------------


class _Record:
    """Shared ``to_dict`` of the angle records (plain floats, JSON-ready)."""

    def to_dict(self) -> dict[str, float]:
        """The fields as a plain dict of floats ([rad] and [m] as documented)."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}  # type: ignore[arg-type]


@dataclass(frozen=True)
class TrunkAngles(_Record):
    """Trunk (thorax) angles.

    Attributes:
        flexion: Inclination of the thorax's long axis from the vertical in the pelvis's
            sagittal plane, + forward (flexion), - backward (extension) [rad].
        side_bend: Inclination out of that plane, + to the left [rad].
        twist: Axial rotation of the thorax relative to the pelvis, the last angle of the
            Cardan sequence flexion, lateral bending, axial rotation (the ISB order for the
            spine; a side bend of a flexed trunk is no twist), + turning to the left [rad].
    """

    flexion: float
    side_bend: float
    twist: float


@dataclass(frozen=True)
class NeckAngles(_Record):
    """Head relative to the thorax.

    Attributes:
        flexion: Tilt of the head's long axis in the thorax's sagittal plane, + forward
            (flexion, looking down), - backward (extension) [rad].
        side_bend: Tilt out of that plane, + to the left [rad].
        twist: Axial rotation of the head relative to the thorax (the same Cardan sequence
            as the trunk's), + turning to the left [rad].
    """

    flexion: float
    side_bend: float
    twist: float


@dataclass(frozen=True)
class ArmAngles(_Record):
    """Angles of one arm, relative to the thorax unless stated.

    Attributes:
        upper_arm_flexion: Angle of the upper arm (shoulder to elbow) from the thorax's
            downward axis, signed: + when the arm points forward or sideways (flexion or
            abduction: an observer scores a raised arm as raised whichever way it goes),
            - when it points more backward than sideways (extension) [rad]. For a movement
            in the sagittal plane this is the flexion angle.
        upper_arm_abduction: Angle between the upper arm and the thorax's sagittal plane,
            + away from the body's midline, - across it [rad].
        upper_arm_elevation: Unsigned angle between the upper arm and the thorax's
            downward axis, 0 hanging, pi/2 horizontal, pi overhead [rad].
        upper_arm_rotation: Axial rotation of the humerus relative to the thorax
            (swing-twist about the upper arm), + external [rad].
        shoulder_raise: Elevation of the pivot-to-shoulder line (the clavicle) above the
            thorax's transverse plane, minus its elevation at the reference posture (a
            shrug) [rad].
        lower_arm_flexion: Elbow flexion, the angle between the upper arm and the forearm
            (elbow to wrist), 0 straight [rad].
        wrist_flexion: Hand relative to the forearm toward the palm (+, flexion) or the
            back of the hand (-, extension) [rad].
        wrist_deviation: Hand relative to the forearm toward the thumb (+, radial) or the
            little finger (-, ulnar) [rad].
        wrist_twist: Forearm rotation from mid-range (thumb forward with the arm hanging),
            + pronation, - supination [rad].
        hand_lateral: Angle of the shoulder-to-grip line out of the thorax's sagittal
            plane, + away from the midline [rad].
        hand_midline: Distance of the grip from the thorax's mid-sagittal plane, + on this
            arm's side, - across the midline [m].
        elbow_height: Height of the elbow above the shoulder, world vertical [m].
    """

    upper_arm_flexion: float
    upper_arm_abduction: float
    upper_arm_elevation: float
    upper_arm_rotation: float
    shoulder_raise: float
    lower_arm_flexion: float
    wrist_flexion: float
    wrist_deviation: float
    wrist_twist: float
    hand_lateral: float
    hand_midline: float
    elbow_height: float


@dataclass(frozen=True)
class LegAngles(_Record):
    """Angles of one leg.

    Attributes:
        knee_flexion: Angle between the thigh (hip to knee) and the shank (knee to ankle),
            0 straight [rad].
        foot_lift: Height of this ankle above the lower of the two ankles [m] (0 for the
            lower foot; a lifted foot bears no weight).
        knee_height: Height of the knee above the lower of the two ankles [m] (about the
            shank length standing; near 0 kneeling).
    """

    knee_flexion: float
    foot_lift: float
    knee_height: float


@dataclass(frozen=True)
class BodyAngles:
    """Ergonomic body angles of one posture (see the module docstring).

    Attributes:
        human: Name of the model.
        trunk: Trunk angles.
        neck: Neck angles, or ``None`` if the model has no head.
        right_arm: Right-arm angles, or ``None`` if the model has no right arm.
        left_arm: Left-arm angles, or ``None``.
        right_leg: Right-leg angles, or ``None`` if the model has no legs.
        left_leg: Left-leg angles, or ``None``.
    """

    human: str
    trunk: TrunkAngles
    neck: NeckAngles | None
    right_arm: ArmAngles | None
    left_arm: ArmAngles | None
    right_leg: LegAngles | None
    left_leg: LegAngles | None

    @property
    def assumed_neutral(self) -> tuple[str, ...]:
        """The parts the model lacks, which the scores treat as neutral."""
        parts = ("neck", "right_arm", "left_arm", "right_leg", "left_leg")
        return tuple(p for p in parts if getattr(self, p) is None)

    @property
    def sides(self) -> tuple[str, ...]:
        """The arms the model has, of ``("right", "left")``."""
        return tuple(s for s in ("right", "left") if self.arm(s) is not None)

    def arm(self, side: str) -> ArmAngles | None:
        """The angles of the ``"right"`` or ``"left"`` arm."""
        return self.right_arm if side == "right" else self.left_arm

    def leg(self, side: str) -> LegAngles | None:
        """The angles of the ``"right"`` or ``"left"`` leg."""
        return self.right_leg if side == "right" else self.left_leg

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: one table per part ([rad], [m]), ``None`` for absent parts."""
        out: dict[str, Any] = {"human": self.human}
        for part in ("trunk", "neck", "right_arm", "left_arm", "right_leg", "left_leg"):
            rec = getattr(self, part)
            out[part] = None if rec is None else rec.to_dict()
        out["assumed_neutral"] = list(self.assumed_neutral)
        return out


# Geometry ---------------------------------------------------------------------------------------


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    # np.cross costs ~20 us on 3-vectors (axis handling); scores run once per study target.
    return np.array(
        [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
    )


def _norm(v: np.ndarray) -> float:
    return math.sqrt(float(v @ v))


def _unit(v: np.ndarray) -> np.ndarray:
    n = _norm(v)
    return v / n if n > 1e-12 else v


def _asin(x: float) -> float:
    return math.asin(min(1.0, max(-1.0, x)))


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    # atan2 of |u x v| and u . v keeps full precision near 0 and pi, unlike acos.
    return math.atan2(_norm(_cross(u, v)), float(u @ v))


def twist_angle(rotation: np.ndarray, axis: npt.ArrayLike) -> float:
    """Twist of a rotation about an axis, from its swing-twist decomposition.

    ``rotation = swing @ twist`` with ``twist`` a rotation about ``axis`` (applied first,
    in the rotated body's own coordinates) and ``swing`` a rotation about an axis
    perpendicular to it. With the quaternion (v, w) of ``rotation`` the twist angle is
    2 atan2(v . axis, w).

    Args:
        rotation: Rotation matrix, (3, 3).
        axis: Unit twist axis, (3,).

    Returns:
        The twist angle in (-pi, pi] [rad].
    """
    quat = pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs()  # [x, y, z, w]
    angle = 2.0 * math.atan2(float(np.dot(quat[:3], np.asarray(axis, dtype=float))), quat[3])
    return math.remainder(angle, 2.0 * math.pi)


class _Calibration:
    """Frame ids and reference offsets of one human and mapping (built once, cached)."""

    def __init__(self, human: Human, frames: BodyFrames):
        missing = [n for n in frames.frame_names() if n not in human.frame_names]
        if missing:
            raise HumanModelError(
                f"the body-frame mapping names frames that '{human.name}' lacks: "
                + ", ".join(sorted(set(missing)))
            )
        self.frames = frames
        self.model = human.model
        self.data = human.model.createData()
        self.ids = {n: human.frame_id(n) for n in frames.frame_names()}
        ref = human.neutral if frames.reference is None else np.asarray(frames.reference)
        if ref.shape != (human.nq,):
            raise InvalidInput(
                f"reference: expected {human.nq} values for '{human.name}', got {ref.size}"
            )
        pos, rot = self._kinematics(ref)
        self.basis = self._reference_basis(pos)
        self.offsets = {n: rot[n].T @ self.basis for n in self.ids}
        # Only the segments whose orientation some angle reads (a study scores every
        # target, so the 25 frames' products would cost a fifth of a solve).
        oriented = {frames.pelvis, frames.thorax, frames.head}
        for side in ("right", "left"):
            arm = frames.arm(side)
            if arm is not None:
                oriented |= {arm.upper_arm, arm.lower_arm, arm.hand}
        self.oriented = tuple(n for n in self.ids if n in oriented)
        self.raise_reference: dict[str, float] = {}
        thorax = self.basis  # the thorax's anatomical frame at the reference
        for side in ("right", "left"):
            arm = frames.arm(side)
            if arm is not None:
                v = thorax.T @ (pos[arm.shoulder] - pos[arm.clavicle or frames.thorax])
                self.raise_reference[side] = math.atan2(v[2], math.hypot(v[0], v[1]))

    def _kinematics(self, q: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        oMf = self.data.oMf
        pos, rot = {}, {}
        for n, i in self.ids.items():
            placement = oMf[i]  # one binding object per frame, then its copies
            pos[n] = placement.translation.copy()
            rot[n] = placement.rotation.copy()
        return pos, rot

    def _reference_basis(self, pos: dict[str, np.ndarray]) -> np.ndarray:
        # Up is the world vertical (the reference stands upright); left is the horizontal
        # direction from the right shoulder to the left one (or to the thorax, for a
        # one-armed model); forward completes the right-handed frame.
        fr = self.frames
        if fr.right_arm is not None and fr.left_arm is not None:
            across = pos[fr.left_arm.shoulder] - pos[fr.right_arm.shoulder]
        elif fr.right_arm is not None:
            across = pos[fr.thorax] - pos[fr.right_arm.shoulder]
        else:
            assert fr.left_arm is not None  # BodyFrames guarantees one arm
            across = pos[fr.left_arm.shoulder] - pos[fr.thorax]
        left = across - np.dot(across, _Z) * _Z
        if _norm(left) < 1e-6:
            raise HumanModelError(
                "the reference posture has the shoulders on a vertical line; it must be "
                "upright standing (see BodyFrames.reference)"
            )
        left = _unit(left)
        return np.column_stack([_cross(left, _Z), left, _Z])

    def evaluate(self, human: Human, q: np.ndarray) -> BodyAngles:
        pos, rot = self._kinematics(q)
        fr = self.frames
        anat = {n: rot[n] @ self.offsets[n] for n in self.oriented}
        pelvis, thorax = anat[fr.pelvis], anat[fr.thorax]
        trunk = _trunk(pelvis, thorax)
        neck = _neck(thorax, anat[fr.head]) if fr.head else None
        arms: dict[str, ArmAngles | None] = {}
        for side in ("right", "left"):
            arm = fr.arm(side)
            arms[side] = None if arm is None else self._arm(side, arm, pos, anat, thorax)
        legs = self._legs(pos)
        return BodyAngles(
            human=human.name,
            trunk=trunk,
            neck=neck,
            right_arm=arms["right"],
            left_arm=arms["left"],
            right_leg=legs["right"],
            left_leg=legs["left"],
        )

    def _arm(
        self,
        side: str,
        arm: ArmFrames,
        pos: dict[str, np.ndarray],
        anat: dict[str, np.ndarray],
        thorax: np.ndarray,
    ) -> ArmAngles:
        out = -1.0 if side == "right" else 1.0  # sign of "away from the midline" along y
        shoulder, elbow, wrist = pos[arm.shoulder], pos[arm.elbow], pos[arm.wrist]
        grip = pos[arm.grip] if arm.grip else wrist
        upper_w = _unit(elbow - shoulder)
        a = thorax.T @ upper_w  # upper arm in thorax axes (x fwd, y left, z up)
        elevation = _angle(a, _DOWN)
        abduction = _asin(out * a[1])
        # Extension only when the arm points more backward than sideways, so that an arm
        # raised sideways a little behind the frontal plane still counts as raised.
        extended = a[0] < 0.0 and -a[0] > abs(a[1])
        flexion = -elevation if extended else elevation
        upper, lower, hand = anat[arm.upper_arm], anat[arm.lower_arm], anat[arm.hand]
        # Twist about the distal (downward at the reference) long axis; external rotation
        # turns the right arm's front outward, i.e. positively about its distal axis.
        humeral = twist_angle(thorax.T @ upper, _DOWN)
        rotation = humeral if side == "right" else -humeral
        pivot = pos[arm.clavicle or self.frames.thorax]
        v = thorax.T @ (shoulder - pivot)
        raise_ = math.atan2(v[2], math.hypot(v[0], v[1])) - self.raise_reference[side]
        lower_arm_flexion = _angle(upper_w, wrist - elbow)
        # Pronation turns the right palm toward +y (medially), negatively about the distal
        # axis; the left palm toward -y, positively.
        forearm = twist_angle(upper.T @ lower, _DOWN)
        pronation = -forearm if side == "right" else forearm
        mid_range = math.pi / 2 if self.frames.palms == "forward" else 0.0
        d = (lower.T @ hand) @ _DOWN  # the hand's long axis in forearm axes
        if self.frames.palms == "forward":
            palmar, radial = np.array([1.0, 0.0, 0.0]), np.array([0.0, out, 0.0])
        else:
            palmar, radial = np.array([0.0, -out, 0.0]), np.array([1.0, 0.0, 0.0])
        g = thorax.T @ (grip - shoulder)
        midline = thorax.T @ (grip - pos[self.frames.thorax])
        return ArmAngles(
            upper_arm_flexion=flexion,
            upper_arm_abduction=abduction,
            upper_arm_elevation=elevation,
            upper_arm_rotation=rotation,
            shoulder_raise=raise_,
            lower_arm_flexion=lower_arm_flexion,
            wrist_flexion=math.atan2(float(d @ palmar), float(d @ _DOWN)),
            wrist_deviation=_asin(float(d @ radial)),
            wrist_twist=math.remainder(pronation - mid_range, 2.0 * math.pi),
            hand_lateral=_asin(out * float(_unit(g)[1])),
            hand_midline=out * float(midline[1]),
            elbow_height=float(elbow[2] - shoulder[2]),
        )

    def _legs(self, pos: dict[str, np.ndarray]) -> dict[str, LegAngles | None]:
        legs = {s: self.frames.leg(s) for s in ("right", "left")}
        present = [leg for leg in legs.values() if leg is not None]
        if not present:
            return {"right": None, "left": None}
        ground = min(float(pos[leg.ankle][2]) for leg in present)
        out: dict[str, LegAngles | None] = {}
        for side, leg in legs.items():
            if leg is None:
                out[side] = None
                continue
            hip, knee, ankle = pos[leg.hip], pos[leg.knee], pos[leg.ankle]
            out[side] = LegAngles(
                knee_flexion=_angle(knee - hip, ankle - knee),
                foot_lift=float(ankle[2]) - ground,
                knee_height=float(knee[2]) - ground,
            )
        return out


def _axial(rel: np.ndarray) -> float:
    # Axial rotation of the spine's Cardan sequence flexion (about y), lateral bending
    # (about x), axial rotation (about z), as ISB recommends for the trunk and neck:
    # rel = Ry(a) Rx(b) Rz(c) has rel[1, 0] = cos b sin c and rel[1, 1] = cos b cos c.
    return math.atan2(float(rel[1, 0]), float(rel[1, 1]))


def _trunk(pelvis: np.ndarray, thorax: np.ndarray) -> TrunkAngles:
    # The pelvis's heading, levelled: the sagittal plane the trunk inclination is read in.
    forward = pelvis[:, 0] - np.dot(pelvis[:, 0], _Z) * _Z
    if _norm(forward) < 1e-6:  # pelvis pitched 90 deg: fall back on its up axis
        forward = pelvis[:, 2] - np.dot(pelvis[:, 2], _Z) * _Z
    forward = _unit(forward)
    left = _cross(_Z, forward)
    up = thorax[:, 2]
    return TrunkAngles(
        flexion=math.atan2(float(up @ forward), float(up @ _Z)),
        side_bend=_asin(float(up @ left)),
        twist=_axial(pelvis.T @ thorax),
    )


def _neck(thorax: np.ndarray, head: np.ndarray) -> NeckAngles:
    rel = thorax.T @ head
    up = rel[:, 2]  # the head's long axis in thorax axes
    return NeckAngles(
        flexion=math.atan2(float(up[0]), float(up[2])),
        side_bend=_asin(float(up[1])),
        twist=_axial(rel),
    )


_CALIBRATIONS: weakref.WeakKeyDictionary[Human, dict[BodyFrames, _Calibration]] = (
    weakref.WeakKeyDictionary()
)


def _calibration(human: Human, frames: BodyFrames) -> _Calibration:
    per_human = _CALIBRATIONS.setdefault(human, {})
    cal = per_human.get(frames)
    if cal is None:
        cal = per_human[frames] = _Calibration(human, frames)
    return cal


def body_angles(
    human: Human,
    q: npt.ArrayLike | str | Mapping[str, float],
    frames: BodyFrames | None = None,
) -> BodyAngles:
    """Ergonomic body angles of a posture, measured from the segment frames.

    Args:
        human: The human.
        q: The posture: (nq,) in joint order [rad or m], a table by joint name, or
            ``"neutral"``.
        frames: The body mapping; ``None`` takes the catalogue's (:func:`body_frames`).

    Returns:
        The :class:`BodyAngles`.

    Note:
        The calibration and a ``pin.Data`` of its own are cached per human and mapping, so
        evaluate one posture at a time per human (as Pinocchio's data require); the
        human's ``data`` is never touched.

    Raises:
        HumanModelError: The model has no mapping, or the mapping names missing frames.
        InvalidInput: The posture is malformed.
    """
    frames = body_frames(human) if frames is None else frames
    qv = human.posture(q if not isinstance(q, np.ndarray) else q.copy())
    return _calibration(human, frames).evaluate(human, qv)


# Cut-offs the methods leave to the observer -----------------------------------------------------


@dataclass(frozen=True)
class Thresholds:
    """Angle and distance cut-offs that RULA, REBA and OWAS leave to the observer.

    The published methods give the bands of the main angles (RULA's upper arm 20/45/90
    degrees, ...) but not when a trunk "is twisted" or a shoulder "is raised"; these are
    this implementation's choices, documented in ``docs/ergonomics.md``. All angles [rad],
    distances [m].

    Attributes:
        neutral_band: Half-width of "upright" (trunk), "neutral" (wrist) and of the
            extension a neck may show and still count as not extended (5 deg, as
            swish1995/Skeleton_analyzer).
        twist: A trunk or neck counts as twisted above this axial rotation (10 deg).
        side_bend: A trunk or neck counts as side-bent above this (10 deg).
        abduction: An upper arm counts as abducted above this (20 deg).
        shoulder_raise: A shoulder counts as raised above this elevation (10 deg).
        humeral_rotation: An upper arm counts as rotated (REBA) above this (45 deg).
        wrist_deviation: A wrist counts as deviated above this (10 deg).
        wrist_twist: A forearm is "at or near the end of its range" (RULA) or "twisted"
            (REBA) beyond this from mid-range (45 deg).
        out_to_side: A hand works out to the side (RULA lower-arm +1) when the
            shoulder-to-grip line leaves the sagittal plane by more than this (30 deg).
        foot_lift: A foot higher than this above the other bears no weight (0.05 m).
        kneeling: A knee lower than this above the lower ankle is on the ground (0.05 m).
        owas_bent: OWAS back "bent" beyond this trunk inclination (20 deg).
        owas_twisted: OWAS back "twisted" beyond this trunk twist or side bend (20 deg).
        owas_knee_bent: OWAS knee "bent" beyond this knee flexion (30 deg).
    """

    neutral_band: float = math.radians(5.0)
    twist: float = math.radians(10.0)
    side_bend: float = math.radians(10.0)
    abduction: float = math.radians(20.0)
    shoulder_raise: float = math.radians(10.0)
    humeral_rotation: float = math.radians(45.0)
    wrist_deviation: float = math.radians(10.0)
    wrist_twist: float = math.radians(45.0)
    out_to_side: float = math.radians(30.0)
    foot_lift: float = 0.05
    kneeling: float = 0.05
    owas_bent: float = math.radians(20.0)
    owas_twisted: float = math.radians(20.0)
    owas_knee_bent: float = math.radians(30.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise InvalidInput(f"thresholds.{f.name}: {value!r} is not a number >= 0")


DEFAULT_THRESHOLDS = Thresholds()

#: Ways the body is supported that geometry cannot tell (``None``: from the geometry).
SUPPORTS = ("standing", "sitting", "walking", "kneeling")


def check_support(support: str | None) -> str | None:
    """Validate a ``support`` argument.

    Args:
        support: ``None`` (read the legs from the posture), or one of :data:`SUPPORTS`.

    Returns:
        The value.

    Raises:
        InvalidInput: Not one of the choices.
    """
    if support is not None and support not in SUPPORTS:
        raise InvalidInput(
            f"support: '{support}' is not one of: {', '.join(SUPPORTS)} (or None for the "
            "posture's geometry)"
        )
    return support


@dataclass(frozen=True)
class LegSupport:
    """How the legs carry the body, read from the posture (or given).

    Attributes:
        kind: ``"standing"``, ``"sitting"``, ``"walking"`` or ``"kneeling"``.
        bearing: Legs that bear weight (``"right"``, ``"left"``): feet on the ground and,
            kneeling, knees on the ground.
        knee_flexion: Largest knee flexion of the bearing legs [rad] (0 without legs).
        assumed: Whether the legs are absent from the model and assumed standing straight.
    """

    kind: str
    bearing: tuple[str, ...]
    knee_flexion: float
    assumed: bool

    @property
    def unilateral(self) -> bool:
        """Whether the body stands on one leg only."""
        return self.kind in ("standing", "kneeling") and len(self.bearing) == 1


def leg_support(
    angles: BodyAngles, support: str | None = None, thresholds: Thresholds = DEFAULT_THRESHOLDS
) -> LegSupport:
    """Which legs bear the body's weight, and how bent they are.

    A fixed-pelvis model has no ground; the lower ankle stands for it. A foot lifted more
    than ``thresholds.foot_lift`` above it bears no weight; a knee within
    ``thresholds.kneeling`` of it is on the ground (kneeling).

    Args:
        angles: Body angles.
        support: ``None`` to read the legs from the posture, or one of :data:`SUPPORTS`.
        thresholds: Cut-offs.

    Returns:
        The :class:`LegSupport`.
    """
    check_support(support)
    legs = {s: angles.leg(s) for s in ("right", "left")}
    present = {s: leg for s, leg in legs.items() if leg is not None}
    if not present:
        return LegSupport(support or "standing", ("right", "left"), 0.0, assumed=True)
    kneeling = [s for s, leg in present.items() if leg.knee_height <= thresholds.kneeling]
    feet = [s for s, leg in present.items() if leg.foot_lift <= thresholds.foot_lift]
    bearing = tuple(s for s in present if s in kneeling or s in feet)
    kind = support or ("kneeling" if kneeling else "standing")
    if kind in ("sitting", "walking"):
        bearing = tuple(present)
    knee = max(present[s].knee_flexion for s in bearing)
    return LegSupport(kind, bearing, knee, assumed=False)
