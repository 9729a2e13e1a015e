"""Body angles for ergonomic scoring, computed geometrically from segment frames.

RULA, REBA and OWAS score postures by body angles an observer reads off a photograph: the
upper arm's flexion relative to the trunk, the trunk's inclination from the vertical, the
neck's flexion relative to the trunk, and so on. A kinematic model's joint values are not
those angles (a shoulder made of three revolute joints has no "flexion" coordinate once the
arm is abducted, and other models order their joints differently), so this module measures
them from the world positions and rotations of the body segments, as a motion-capture
system does. Each model declares which of its frames are the segments and joint centres
(:class:`~posture.ergonomics.frames.BodyFrames`, :mod:`posture.ergonomics.frames`).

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
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from posture.ergonomics.frames import ArmFrames, BodyFrames, body_frames
from posture.exceptions import HumanModelError, InvalidInput
from posture.humans import Human

__all__ = [
    "ArmAngles",
    "BodyAngles",
    "LegAngles",
    "NeckAngles",
    "TrunkAngles",
    "body_angles",
    "twist_angle",
]

_Z = np.array([0.0, 0.0, 1.0])
_DOWN = np.array([0.0, 0.0, -1.0])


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
    # Written out: np.cross's axis handling dominates on 3-vectors (docs/design/humans.md).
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
