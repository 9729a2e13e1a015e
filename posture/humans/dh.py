"""Build a Pinocchio model from a Denavit-Hartenberg table.

A DH table (usually a TOML file under ``humans/``) lists the joints of a serial chain in
standard DH convention. Link i, between joint i and joint i+1, carries DH frame i, and
the transform from frame i-1 to frame i is

    T_{i-1,i} = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)      (revolute joint i)
    T_{i-1,i} = Rz(theta_i) Tz(d_i + q_i) Tx(a_i) Rx(alpha_i)      (prismatic joint i)

so joint i moves about or along z_{i-1} (Mi et al. 2004, Eq. 2: 0T_n = 0T_1 ... n-1T_n).
In the Pinocchio model, joint i is a revolute-Z (prismatic-Z) joint placed in its parent
joint frame at F_{i-1} = Rz(theta_{i-1}) Tz(d_{i-1}) Tx(a_{i-1}) Rx(alpha_{i-1}), with
F_0 = the base pose. Every joint gets a BODY frame ``<joint>_link`` at F_i (DH frame i),
the inertia of link i at F_i * com, and the table's ``[[frames]]`` become OP_FRAMEs.

The TOML schema is in :class:`DHSpec`; errors name the field (``joints.3.alpha``).
"""

from __future__ import annotations

import copy
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from posture.exceptions import HumanModelError, TaskFileError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.10
    import tomli as tomllib

__all__ = [
    "CONVENTIONS",
    "DELEVA_SEGMENTS",
    "JOINT_TYPES",
    "DHFrameSpec",
    "DHJointSpec",
    "DHModel",
    "DHSpec",
    "DHTableError",
    "build_dh_model",
    "dh_transform",
    "load_dh_file",
    "parse_dh_spec",
]

#: DH conventions understood by the builder.
CONVENTIONS: tuple[str, ...] = ("standard",)

#: Joint types of a DH row.
JOINT_TYPES: tuple[str, ...] = ("revolute", "prismatic")

#: Segment names of de Leva (1996) Table 4, in snake case.
DELEVA_SEGMENTS: tuple[str, ...] = (
    "head",
    "trunk",
    "upper_trunk",
    "mid_trunk",
    "lower_trunk",
    "upper_arm",
    "forearm",
    "hand",
    "thigh",
    "shank",
    "foot",
)

SEXES: tuple[str, ...] = ("female", "male")

_TOP_KEYS = ("name", "description", "convention", "reference", "base", "joints", "frames")
_REFERENCE_KEYS = ("stature", "mass", "sex")
_BASE_KEYS = ("xyz", "rpy")
_JOINT_KEYS = (
    "name",
    "type",
    "theta",
    "d",
    "a",
    "alpha",
    "lower",
    "upper",
    "neutral",
    "weight",
    "mass",
    "com",
    "inertia",
    "segment",
    "effort",
    "description",
)
_FRAME_KEYS = ("name", "joint", "xyz", "rpy")
# Pinocchio names the root frame "universe"; a joint or frame of that name would clash.
_RESERVED_NAMES = ("universe",)
# Principal moments of a rigid body obey I_a + I_b >= I_c; allow round-off.
_INERTIA_SLACK = 1e-9


class DHTableError(TaskFileError, HumanModelError):
    """A DH table does not follow the schema.

    It is both a :class:`~posture.exceptions.TaskFileError` (so it carries ``field`` and
    ``source``) and a :class:`~posture.exceptions.HumanModelError` (the human model cannot
    be built), so either ``except`` clause catches it.
    """


@dataclass(frozen=True)
class DHJointSpec:
    """One validated row of a DH table.

    Attributes:
        name: Joint name, unique in the table.
        type: ``"revolute"`` or ``"prismatic"``.
        theta: Constant offset of the rotation about z_{i-1} [rad].
        d: Offset along z_{i-1} [m].
        a: Length along x_i [m].
        alpha: Twist about x_i [rad].
        lower: Lower joint limit [rad] or [m].
        upper: Upper joint limit [rad] or [m].
        neutral: Neutral (most comfortable) value of the joint [rad] or [m].
        weight_below: Discomfort weight when q - q_N < 0.
        weight_above: Discomfort weight when q - q_N > 0.
        mass: Mass of link i [kg].
        com: Centre of mass of link i in DH frame i [m], shape (3,).
        inertia: Principal moments of inertia about the COM, along the axes of DH
            frame i [kg m^2], shape (3,).
        segment: de Leva segment that link i belongs to, or None.
        effort: Joint strength [N m] or [N], or None if not given.
        description: Free text.
    """

    name: str
    type: str
    theta: float
    d: float
    a: float
    alpha: float
    lower: float
    upper: float
    neutral: float
    weight_below: float
    weight_above: float
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]
    segment: str | None
    effort: float | None
    description: str


@dataclass(frozen=True)
class DHFrameSpec:
    """An operational frame attached to the DH frame of one joint.

    Attributes:
        name: Frame name.
        joint: Name of the joint whose DH frame (frame i of joint i) carries the frame.
        xyz: Position in that DH frame [m], shape (3,).
        rpy: Orientation in that DH frame, roll-pitch-yaw as in URDF [rad], shape (3,).
    """

    name: str
    joint: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]


@dataclass(frozen=True)
class DHSpec:
    """A validated DH table.

    Schema (TOML; every table and key is checked, errors name the field as ``joints.3.alpha``):

    .. code-block:: toml

        name = "iowa15"
        description = "..."
        convention = "standard"
        [reference]              # the body the lengths and masses describe
        stature = 1.75           # [m]
        mass = 75.0              # [kg]
        sex = "male"             # male | female
        [base]                   # pose of DH frame 0 in the world frame
        xyz = [0.0, 0.0, 0.0]    # [m]
        rpy = [0.0, 0.0, 0.0]    # [rad], roll-pitch-yaw as in URDF
        [[joints]]
        name = "q1"
        type = "revolute"        # revolute | prismatic
        theta = 0.0              # [rad]
        d = 0.0                  # [m]
        a = 0.0                  # [m]
        alpha = 0.0              # [rad]
        lower = -0.5             # [rad] or [m]
        upper = 0.5
        neutral = 0.0            # optional, default 0
        weight = 10.0            # optional: a number or [below, above]; default 1
        mass = 0.0               # optional [kg] of link i
        com = [0.0, 0.0, 0.0]    # optional [m] in DH frame i
        inertia = [0.0, 0.0, 0.0]  # optional principal moments about the COM [kg m^2]
        segment = "trunk"        # optional de Leva segment of link i (DELEVA_SEGMENTS)
        effort = 100.0           # optional [N m] or [N]
        description = "..."      # optional free text
        [[frames]]
        name = "right_fingertip"
        joint = "q15"            # attached to DH frame i of this joint
        xyz = [0.0, 0.0, 0.0]    # [m] in that DH frame
        rpy = [0.0, 0.0, 0.0]    # [rad]

    Any other top-level key (for example a ``[paper_frame]`` table) is kept in
    :attr:`DHModel.extras`.

    Attributes:
        name: Model name.
        description: Free text.
        convention: DH convention, one of :data:`CONVENTIONS`.
        reference: Body the lengths and masses describe: ``stature`` [m], ``mass``
            [kg] and ``sex``; empty if the table gives none.
        base_xyz: Position of DH frame 0 in the world frame [m], shape (3,).
        base_rpy: Orientation of DH frame 0 in the world frame [rad], shape (3,).
        joints: The rows, base to tip.
        frames: The operational frames.
        extras: Every other top-level entry of the table, unchanged.
    """

    name: str
    description: str
    convention: str
    reference: dict[str, Any]
    base_xyz: tuple[float, float, float]
    base_rpy: tuple[float, float, float]
    joints: tuple[DHJointSpec, ...]
    frames: tuple[DHFrameSpec, ...]
    extras: dict[str, Any]


@dataclass(frozen=True, eq=False)
class DHModel:
    """A Pinocchio model built from a DH table, with its posture metadata.

    Attributes:
        model: The Pinocchio model; joint k (1-based in Pinocchio) is row k of the table.
        name: Model name.
        description: Free text from the table.
        joint_names: Joint names, base to tip, shape (nq,).
        neutral: Neutral posture q_N [rad] or [m], shape (nq,).
        weights_below: Discomfort weights for q - q_N < 0, shape (nq,).
        weights_above: Discomfort weights for q - q_N > 0, shape (nq,).
        segments: Joint name -> de Leva segment of its link, for the joints that give one.
        reference: Body the lengths and masses describe (``stature`` [m], ``mass`` [kg],
            ``sex``).
        extras: Every other top-level entry of the table (for example ``paper_frame``).
        spec: The validated table the model was built from.
    """

    model: pin.Model
    name: str
    description: str
    joint_names: tuple[str, ...]
    neutral: np.ndarray
    weights_below: np.ndarray
    weights_above: np.ndarray
    segments: dict[str, str]
    reference: dict[str, Any]
    extras: dict[str, Any]
    spec: DHSpec

    @property
    def nq(self) -> int:
        """Number of joint coordinates."""
        return int(self.model.nq)

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of the operational frames of the table."""
        return tuple(f.name for f in self.spec.frames)


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:  # (4, 4)
    """Standard DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha).

    Args:
        theta: Rotation about z [rad].
        d: Translation along z [m].
        a: Translation along the rotated x [m].
        alpha: Rotation about the rotated x [rad].

    Returns:
        Homogeneous transform, shape (4, 4).
    """
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


# --------------------------------------------------------------------------- parsing


def _fail(message: str, field: str, source: str | None) -> DHTableError:
    return DHTableError(message, field=field, source=source)


def _check_keys(
    table: Mapping[str, Any], valid: Sequence[str], where: str, source: str | None
) -> None:
    for key in table:
        if key not in valid:
            field = f"{where}.{key}" if where else str(key)
            raise _fail(f"unknown key '{key}'; valid keys: {', '.join(valid)}", field, source)


def _table(value: Any, field: str, source: str | None) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise _fail(f"must be a table (mapping), got {type(value).__name__}", field, source)
    return value


def _number(value: Any, field: str, source: str | None) -> float:
    # bool is an int subclass; "true" is never a length.
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
        raise _fail(f"must be a number, got {value!r}", field, source)
    out = float(value)
    if not math.isfinite(out):
        raise _fail(f"must be a finite number, got {value!r}", field, source)
    return out


def _vector3(value: Any, field: str, source: str | None) -> tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise _fail(f"must be a list of 3 numbers, got {value!r}", field, source)
    if len(value) != 3:
        raise _fail(f"must be a list of 3 numbers, got {len(value)} values", field, source)
    x, y, z = (_number(v, f"{field}.{k}", source) for k, v in enumerate(value))
    return (x, y, z)


def _string(value: Any, field: str, source: str | None) -> str:
    if not isinstance(value, str):
        raise _fail(f"must be a string, got {value!r}", field, source)
    return value


def _name(value: Any, field: str, source: str | None) -> str:
    name = _string(value, field, source)
    if not name.strip():
        raise _fail("must be a non-empty string", field, source)
    if name in _RESERVED_NAMES:
        raise _fail(f"'{name}' is reserved by Pinocchio", field, source)
    return name


def _choice(value: Any, valid: Sequence[str], field: str, source: str | None) -> str:
    if not isinstance(value, str) or value not in valid:
        raise _fail(f"invalid value {value!r}; valid choices: {', '.join(valid)}", field, source)
    return value


def _required(table: Mapping[str, Any], key: str, where: str, source: str | None) -> Any:
    if key not in table:
        field = f"{where}.{key}" if where else key
        raise _fail("missing required field", field, source)
    return table[key]


def _parse_weight(value: Any, field: str, source: str | None) -> tuple[float, float]:
    if isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        if len(value) != 2:
            raise _fail(
                f"must be a number or a list [below, above] of 2 numbers, got {len(value)} values",
                field,
                source,
            )
        below = _number(value[0], f"{field}.0", source)
        above = _number(value[1], f"{field}.1", source)
    else:
        below = above = _number(value, field, source)
    for k, w in enumerate((below, above)):
        if w < 0.0:
            raise _fail(f"weights must be >= 0, got {w}", f"{field}.{k}", source)
    return below, above


def _parse_joint(raw: Any, index: int, source: str | None) -> DHJointSpec:
    where = f"joints.{index}"
    row = _table(raw, where, source)
    _check_keys(row, _JOINT_KEYS, where, source)

    def num(key: str, default: float | None = None) -> float:
        if key not in row and default is not None:
            return default
        return _number(_required(row, key, where, source), f"{where}.{key}", source)

    name = _name(_required(row, "name", where, source), f"{where}.name", source)
    jtype = _choice(_required(row, "type", where, source), JOINT_TYPES, f"{where}.type", source)
    lower = num("lower")
    upper = num("upper")
    if lower > upper:
        raise _fail(
            f"lower limit {lower} is above upper limit {upper}",
            f"{where}.lower",
            source,
        )
    neutral = num("neutral", 0.0)
    if not lower <= neutral <= upper:
        raise _fail(
            f"neutral {neutral} is outside the limits [{lower}, {upper}]",
            f"{where}.neutral",
            source,
        )
    below, above = _parse_weight(row.get("weight", 1.0), f"{where}.weight", source)
    mass = num("mass", 0.0)
    if mass < 0.0:
        raise _fail(f"must be >= 0, got {mass}", f"{where}.mass", source)
    com = _vector3(row.get("com", (0.0, 0.0, 0.0)), f"{where}.com", source)
    inertia = _vector3(row.get("inertia", (0.0, 0.0, 0.0)), f"{where}.inertia", source)
    if min(inertia) < 0.0:
        raise _fail(
            f"principal moments must be >= 0, got {list(inertia)}",
            f"{where}.inertia",
            source,
        )
    total = sum(inertia)
    if any(2.0 * m > total + _INERTIA_SLACK for m in inertia):
        raise _fail(
            f"principal moments {list(inertia)} break the triangle inequality "
            "(each must be <= the sum of the other two)",
            f"{where}.inertia",
            source,
        )
    segment = None
    if "segment" in row:
        segment = _choice(row["segment"], DELEVA_SEGMENTS, f"{where}.segment", source)
    effort = None
    if "effort" in row:
        effort = num("effort")
        if effort <= 0.0:
            raise _fail(f"must be > 0, got {effort}", f"{where}.effort", source)
    description = _string(row.get("description", ""), f"{where}.description", source)
    return DHJointSpec(
        name=name,
        type=jtype,
        theta=num("theta", 0.0),
        d=num("d", 0.0),
        a=num("a", 0.0),
        alpha=num("alpha", 0.0),
        lower=lower,
        upper=upper,
        neutral=neutral,
        weight_below=below,
        weight_above=above,
        mass=mass,
        com=com,
        inertia=inertia,
        segment=segment,
        effort=effort,
        description=description,
    )


def _parse_frame(
    raw: Any, index: int, joint_names: Sequence[str], source: str | None
) -> DHFrameSpec:
    where = f"frames.{index}"
    row = _table(raw, where, source)
    _check_keys(row, _FRAME_KEYS, where, source)
    name = _name(_required(row, "name", where, source), f"{where}.name", source)
    joint = _string(_required(row, "joint", where, source), f"{where}.joint", source)
    if joint not in joint_names:
        raise _fail(
            f"unknown joint '{joint}'; valid joints: {', '.join(joint_names)}",
            f"{where}.joint",
            source,
        )
    xyz = _vector3(row.get("xyz", (0.0, 0.0, 0.0)), f"{where}.xyz", source)
    rpy = _vector3(row.get("rpy", (0.0, 0.0, 0.0)), f"{where}.rpy", source)
    return DHFrameSpec(name=name, joint=joint, xyz=xyz, rpy=rpy)


def _parse_reference(raw: Any, source: str | None) -> dict[str, Any]:
    table = _table(raw, "reference", source)
    _check_keys(table, _REFERENCE_KEYS, "reference", source)
    out: dict[str, Any] = {}
    for key in ("stature", "mass"):
        value = _number(_required(table, key, "reference", source), f"reference.{key}", source)
        if value <= 0.0:
            raise _fail(f"must be > 0, got {value}", f"reference.{key}", source)
        out[key] = value
    out["sex"] = _choice(
        _required(table, "sex", "reference", source), SEXES, "reference.sex", source
    )
    return out


def parse_dh_spec(spec: Mapping[str, Any], source: str | None = None) -> DHSpec:
    """Validate a DH-table mapping (for example parsed TOML).

    Args:
        spec: The table, see :class:`DHSpec` for the schema.
        source: File the mapping came from, used in error messages.

    Returns:
        The validated table.

    Raises:
        DHTableError: A field is missing, unknown, of the wrong type, not finite or
            inconsistent (lower > upper, neutral outside the limits, duplicate names,
            a frame on an unknown joint). The error's ``field`` names it.
    """
    top = _table(spec, "", source)
    name = _name(_required(top, "name", "", source), "name", source)
    description = _string(top.get("description", ""), "description", source)
    convention = _choice(top.get("convention", "standard"), CONVENTIONS, "convention", source)
    reference = _parse_reference(top["reference"], source) if "reference" in top else {}

    base = _table(top.get("base", {}), "base", source)
    _check_keys(base, _BASE_KEYS, "base", source)
    base_xyz = _vector3(base.get("xyz", (0.0, 0.0, 0.0)), "base.xyz", source)
    base_rpy = _vector3(base.get("rpy", (0.0, 0.0, 0.0)), "base.rpy", source)

    raw_joints = _required(top, "joints", "", source)
    if isinstance(raw_joints, (str, bytes, Mapping)) or not isinstance(raw_joints, Sequence):
        raise _fail("must be an array of tables ([[joints]])", "joints", source)
    if not raw_joints:
        raise _fail("must list at least one joint", "joints", source)
    joints = tuple(_parse_joint(row, k, source) for k, row in enumerate(raw_joints))

    taken: dict[str, str] = {}
    for k, joint in enumerate(joints):
        for used in (joint.name, f"{joint.name}_link"):
            if used in taken:
                raise _fail(
                    f"name '{used}' is already used by {taken[used]}",
                    f"joints.{k}.name",
                    source,
                )
            taken[used] = f"joints.{k}"
    joint_names = [j.name for j in joints]

    raw_frames = top.get("frames", [])
    if isinstance(raw_frames, (str, bytes, Mapping)) or not isinstance(raw_frames, Sequence):
        raise _fail("must be an array of tables ([[frames]])", "frames", source)
    frames = tuple(_parse_frame(row, k, joint_names, source) for k, row in enumerate(raw_frames))
    for k, frame in enumerate(frames):
        if frame.name in taken:
            raise _fail(
                f"name '{frame.name}' is already used by {taken[frame.name]}",
                f"frames.{k}.name",
                source,
            )
        taken[frame.name] = f"frames.{k}"

    extras = {key: copy.deepcopy(value) for key, value in top.items() if key not in _TOP_KEYS}
    return DHSpec(
        name=name,
        description=description,
        convention=convention,
        reference=reference,
        base_xyz=base_xyz,
        base_rpy=base_rpy,
        joints=joints,
        frames=frames,
        extras=extras,
    )


# -------------------------------------------------------------------------- building


def _se3(xyz: Sequence[float], rpy: Sequence[float]) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.asarray(xyz, dtype=float))


def _dh_se3(joint: DHJointSpec) -> pin.SE3:
    """F_i: DH frame i in the frame of joint i (joint variable excluded)."""
    return pin.SE3(dh_transform(joint.theta, joint.d, joint.a, joint.alpha))


def _readonly(values: Sequence[float]) -> np.ndarray:
    out = np.array(values, dtype=float)
    out.setflags(write=False)
    return out


def build_dh_model(spec: Mapping[str, Any], source: str | None = None) -> DHModel:
    """Build a Pinocchio model from a DH-table mapping.

    Args:
        spec: The table (for example parsed TOML), see :class:`DHSpec`.
        source: File the mapping came from, used in error messages.

    Returns:
        The model and its posture metadata.

    Raises:
        DHTableError: The mapping does not follow the schema.
    """
    dh = parse_dh_spec(spec, source)
    model = pin.Model()
    model.name = dh.name

    parent_joint = 0
    parent_frame = 0  # "universe"
    placement = _se3(dh.base_xyz, dh.base_rpy)  # F_0
    joint_ids: dict[str, int] = {}
    dh_frames: dict[str, pin.SE3] = {}
    for joint in dh.joints:
        joint_model = pin.JointModelRZ() if joint.type == "revolute" else pin.JointModelPZ()
        effort = math.inf if joint.effort is None else joint.effort
        jid = model.addJoint(
            parent_joint,
            joint_model,
            placement,
            joint.name,
            np.array([effort]),
            np.array([math.inf]),
            np.array([joint.lower]),
            np.array([joint.upper]),
        )
        f_i = _dh_se3(joint)
        body_placement = f_i * pin.SE3(np.eye(3), np.asarray(joint.com))
        inertia = pin.Inertia(joint.mass, np.zeros(3), np.diag(joint.inertia))
        model.appendBodyToJoint(jid, inertia, body_placement)
        # Frame tree as the URDF parser builds it: link i-1 -> joint i -> link i.
        joint_frame = model.addJointFrame(jid, parent_frame)
        parent_frame = model.addBodyFrame(f"{joint.name}_link", jid, f_i, joint_frame)
        joint_ids[joint.name] = jid
        dh_frames[joint.name] = f_i
        parent_joint = jid
        placement = f_i  # F_i places joint i+1 in joint i

    for frame in dh.frames:
        jid = joint_ids[frame.joint]
        link_frame = model.getFrameId(f"{frame.joint}_link", pin.FrameType.BODY)
        model.addFrame(
            pin.Frame(
                frame.name,
                jid,
                link_frame,
                dh_frames[frame.joint] * _se3(frame.xyz, frame.rpy),
                pin.FrameType.OP_FRAME,
            )
        )

    return DHModel(
        model=model,
        name=dh.name,
        description=dh.description,
        joint_names=tuple(j.name for j in dh.joints),
        neutral=_readonly([j.neutral for j in dh.joints]),
        weights_below=_readonly([j.weight_below for j in dh.joints]),
        weights_above=_readonly([j.weight_above for j in dh.joints]),
        segments={j.name: j.segment for j in dh.joints if j.segment is not None},
        reference=dict(dh.reference),
        extras=copy.deepcopy(dh.extras),
        spec=dh,
    )


def load_dh_file(path: str | Path) -> DHModel:
    """Load a DH-table TOML file and build its model.

    Args:
        path: The ``.toml`` file.

    Returns:
        The model and its posture metadata.

    Raises:
        DHTableError: The file cannot be read, is not valid TOML, or does not follow
            the schema; the error names the file and the field.
    """
    source = str(path)
    try:
        with open(path, "rb") as stream:
            data = tomllib.load(stream)
    except FileNotFoundError:
        raise _fail("no such file", "", source) from None
    except OSError as error:
        raise _fail(f"cannot read the file: {error}", "", source) from error
    except tomllib.TOMLDecodeError as error:
        raise _fail(f"not valid TOML: {error}", "", source) from error
    return build_dh_model(data, source=source)
