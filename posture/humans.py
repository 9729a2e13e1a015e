"""Human models: loading, anthropometric scaling, and forward kinematics.

A :class:`Human` wraps a Pinocchio model (never modifies it behind the user's back) and adds
what posture prediction needs: joint names in q order, limits, a neutral posture, default
discomfort weights and named operational frames, all in the world frame of
``docs/conventions.md`` (x forward, y left, z up, metres, radians, origin at the pelvis).

:func:`load_human` builds one from the catalogue in ``humans/`` (``"full_body"``,
``"iowa15"``), from a population preset (``"female_p5"``, ...), or from the user's own URDF or
DH-table TOML, optionally scaled by stature, mass and sex (de Leva 1996).
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from posture.exceptions import (
    FrameNotFound,
    HumanModelError,
    InvalidInput,
    JointNotFound,
    UnknownHuman,
)
from posture.validation import finite_number as _finite

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

_ONE_DOF_JOINTS = (
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelRevoluteUnaligned",
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelPrismaticUnaligned",
)


def data_dir(kind: str) -> Path:
    """The directory of shipped data: ``humans`` or ``tasks``.

    In a wheel the data live in ``posture/_data/<kind>``; in a source checkout (and an
    editable install) they are the top-level ``humans/`` and ``tasks/`` folders.

    Args:
        kind: ``"humans"`` or ``"tasks"``.

    Returns:
        The directory path.
    """
    here = Path(__file__).resolve().parent
    for candidate in (here / "_data" / kind, here.parent / kind):
        if candidate.is_dir():
            return candidate
    raise HumanModelError(f"posture's '{kind}' data directory is missing (looked in {here})")


def example_robot_data_file(relative: str) -> Path:
    """Locate a file of the installed ``example-robot-data`` wheel.

    The PyPI wheel has no Python loader; it installs its robots under the cmeel prefix
    ``cmeel.prefix/share/example-robot-data/robots/``.

    Args:
        relative: Path below ``robots/``, e.g. ``"human_description/robots/human.urdf"``.

    Returns:
        The absolute path of the file.

    Raises:
        HumanModelError: If the distribution or the file is not installed.
    """
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError as exc:
        raise HumanModelError(
            "the 'example-robot-data' package is not installed; "
            "install it with: pip install example-robot-data"
        ) from exc
    prefix = Path(str(dist.locate_file("cmeel.prefix")))
    path = prefix / "share" / "example-robot-data" / "robots" / relative
    if not path.is_file():
        raise HumanModelError(
            f"example-robot-data {dist.version} is installed but has no '{relative}' "
            f"(looked for {path}); reinstall it with: pip install --force-reinstall "
            "example-robot-data"
        )
    return path


@dataclass(frozen=True)
class HumanSpec:
    """What a catalogue or user file says about a human, before Pinocchio builds it.

    Attributes:
        name: Model name.
        description: One line for listings.
        source: The file the spec came from.
        kind: ``"urdf"`` or ``"dh"``.
    """

    name: str
    description: str
    source: Path
    kind: str


class Kinematics:
    """Forward kinematics and frame Jacobians of one posture of one human.

    Computed once per posture and shared by every goal and cost term evaluated at it. It
    reads the human's Pinocchio ``Data``, so it is valid until the next :class:`Kinematics`
    of the same human is built (one evaluation at a time per human, as in Pinocchio).

    Attributes:
        human: The human.
        q: The posture, shape (nq,) [rad or m].
    """

    def __init__(self, human: Human, q: np.ndarray):
        self.human = human
        self.q = q
        model, data = human.model, human.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        self._jacobians: dict[int, np.ndarray] = {}

    def position(self, frame: str | int) -> np.ndarray:
        """Frame origin in the world frame, shape (3,) [m]."""
        fid = frame if isinstance(frame, int) else self.human.frame_id(frame)
        return self.human.data.oMf[fid].translation

    def rotation(self, frame: str | int) -> np.ndarray:
        """Frame orientation in the world frame (columns are the frame axes), (3, 3)."""
        fid = frame if isinstance(frame, int) else self.human.frame_id(frame)
        return self.human.data.oMf[fid].rotation

    def jacobian(self, frame: str | int) -> np.ndarray:
        """Frame Jacobian [linear; angular] at the frame origin, world axes, (6, nv).

        Pinocchio's ``LOCAL_WORLD_ALIGNED`` Jacobian: rows 0-2 give d(position)/dq (Zhao and
        Badler eq. 5, u x (r - r_i)), rows 3-5 the angular velocity, so that
        d(v)/dq_i = u_i x v for any vector v fixed to the frame (eq. 6).
        """
        fid = frame if isinstance(frame, int) else self.human.frame_id(frame)
        jac = self._jacobians.get(fid)
        if jac is None:
            jac = pin.getFrameJacobian(
                self.human.model, self.human.data, fid, pin.LOCAL_WORLD_ALIGNED
            )
            self._jacobians[fid] = jac
        return jac

    def point_hessian_dot(self, frame: str | int, v: np.ndarray) -> np.ndarray:
        """Second derivative of v . p(q), p the frame origin: sum_i v_i d2 p_i / dq dq, (nv, nv).

        For a chain of revolute and prismatic joints, column b of the position Jacobian
        turns with every joint a at or above it, d J_b / d q_a = w_a x J_b (w_a the angular
        column of joint a, zero for a prismatic joint), and d J_a / d q_b = w_a x J_b too
        when b is below a (Zhao and Badler eq. 5 differentiated). So entry (a, b), a <= b
        in Pinocchio's joint order (parents first), is w_a . (J_b x v), and the matrix is
        symmetric. Exact for any fixed-base tree of 1-DOF joints.
        """
        jac = self.jacobian(frame)
        m = jac[3:].T @ np.cross(jac[:3], v, axis=0)  # (nv, nv): w_a . (J_b x v)
        upper = np.triu(m)
        return upper + np.triu(m, 1).T


class Human:
    """A human (or any fixed-base 1-DOF-joint) model in posture's world frame.

    Attributes:
        name: Model name (``"full_body"``, ``"iowa15"``, a file stem).
        model: The Pinocchio model.
        data: Its Pinocchio data (one per human; not thread-safe).
        joint_names: Joint names in q order.
        neutral: Neutral posture q_N (Mi et al. 2004), shape (nq,).
        weights_below: Discomfort weight of each joint for q - q_N < 0, (nq,).
        weights_above: Discomfort weight of each joint for q - q_N > 0, (nq,).
        body: The anthropometric body the model represents (stature, mass, sex), or
            ``None`` when unknown (a plain URDF).
        segment_map: Joint -> de Leva segment map and reference body used for scaling
            (:class:`posture.anthropometry.SegmentMap`), or ``None``.
        description: One line for listings.
    """

    def __init__(
        self,
        name: str,
        model: pin.Model,
        neutral: npt.ArrayLike | None = None,
        weights_below: npt.ArrayLike | None = None,
        weights_above: npt.ArrayLike | None = None,
        body: Any = None,
        segment_map: Any = None,
        description: str = "",
        root_mass: float | None = None,
    ):
        for jid in range(1, model.njoints):
            shortname = model.joints[jid].shortname()
            if shortname not in _ONE_DOF_JOINTS:
                raise HumanModelError(
                    f"joint '{model.names[jid]}' of model '{name}' is a {shortname}; "
                    "posture supports fixed-base models whose joints are revolute or "
                    "prismatic with one degree of freedom"
                )
        self.name = name
        self.model = model
        self.data = model.createData()
        # Held by every solve of this human (posture.solvers.locking.serialised): its
        # solves share data, solver_data and solver_cache, so threads take turns.
        self.solver_lock = threading.RLock()
        # The convenience queries below use their own data, so that they never invalidate
        # a live Kinematics.
        self._query = model.createData()
        self.description = description
        self.segment_map = segment_map
        self.body = body if body is not None else getattr(segment_map, "reference", None)
        nq = model.nq
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        self._joint_index = {n: i for i, n in enumerate(self.joint_names)}
        self._frame_ids = {f.name: i for i, f in enumerate(model.frames)}
        self.neutral = self._vector(neutral, 0.0, "neutral")
        self.weights_below = self._vector(weights_below, 1.0, "weights_below")
        self.weights_above = self._vector(weights_above, 1.0, "weights_above")
        self.lower = np.array(model.lowerPositionLimit, dtype=float)
        self.upper = np.array(model.upperPositionLimit, dtype=float)
        if nq != model.nv:
            raise HumanModelError(f"model '{name}' has nq != nv")
        if not self.within_limits(self.neutral, tol=1e-9):
            raise HumanModelError(f"the neutral posture of '{name}' violates joint limits")
        # The root link of a fixed-base URDF is merged into the universe (joint 0); its mass
        # counts for the body even though computeTotalMass skips it.
        self.root_mass = float(model.inertias[0].mass if root_mass is None else root_mass)

    def _vector(self, values: npt.ArrayLike | None, default: float, field: str) -> np.ndarray:
        if values is None:
            return np.full(self.nq, default)
        arr = np.array(values, dtype=float).reshape(-1)
        if arr.shape != (self.nq,) or not np.all(np.isfinite(arr)):
            raise HumanModelError(f"{field} of '{self.name}' must be {self.nq} finite values")
        return arr

    def __repr__(self) -> str:
        body = f", body={self.body}" if self.body is not None else ""
        return f"Human(name={self.name!r}, nq={self.nq}{body})"

    # Model facts --------------------------------------------------------------------------

    @property
    def nq(self) -> int:
        """Number of joint coordinates."""
        return self.model.nq

    @cached_property
    def solver_data(self) -> pin.Data:
        """A Pinocchio data reserved for solvers' fused evaluators (one solve at a time).

        Creating a ``pin.Data`` costs about a millisecond for the full body, as much as a
        warm-started solve; solvers reuse this one instead.
        """
        return self.model.createData()

    @cached_property
    def solver_cache(self) -> dict:
        """Precomputations solvers keep per model (keys are the solvers' own tuples)."""
        return {}

    @cached_property
    def frame_names(self) -> tuple[str, ...]:
        """Names of every frame (links, joints and operational frames)."""
        return tuple(f.name for f in self.model.frames)

    @property
    def total_mass(self) -> float:
        """Total body mass including the fixed root link [kg]."""
        return float(pin.computeTotalMass(self.model)) + self.root_mass

    def frame_id(self, frame: str) -> int:
        """Pinocchio frame index of a frame name.

        Raises:
            FrameNotFound: With the valid names, if the frame does not exist.
        """
        try:
            return self._frame_ids[frame]
        except (KeyError, TypeError):
            raise FrameNotFound(str(frame), self._frame_ids) from None

    def joint_index(self, joint: str) -> int:
        """Index of a joint in q.

        Raises:
            JointNotFound: With the valid names, if the joint does not exist.
        """
        try:
            return self._joint_index[joint]
        except (KeyError, TypeError):
            raise JointNotFound(str(joint), self.joint_names) from None

    def chain(self, frame: str, root: str | None = None) -> tuple[int, ...]:
        """The constraint chain of a frame (Zhao and Badler section 3 and 5).

        Args:
            frame: End-effector frame.
            root: Joint at which the chain starts; ``None`` starts at the model root.

        Returns:
            q indices of the joints from ``root`` (inclusive) to the frame, root first.

        Raises:
            InvalidInput: If ``root`` is not an ancestor of the frame.
        """
        fid = self.frame_id(frame)
        support = list(self.model.supports[self.model.frames[fid].parentJoint])[1:]
        if root is not None:
            jid = self.joint_index(root) + 1
            if jid not in support:
                raise InvalidInput(
                    f"chain root '{root}' does not move frame '{frame}'; valid roots: "
                    + ", ".join(self.model.names[j] for j in support)
                )
            support = support[support.index(jid) :]
        return tuple(self.model.idx_qs[j] for j in support)

    # Postures -----------------------------------------------------------------------------

    def posture(self, values: Any, field: str = "q") -> np.ndarray:
        """Validate a posture given as a sequence in joint order or a table by joint name.

        Args:
            values: ``"neutral"``, a sequence of nq numbers, or a mapping joint -> value
                (joints not named take their neutral value).
            field: Name used in error messages.

        Returns:
            The posture, shape (nq,).

        Raises:
            InvalidInput: Wrong length, non-finite values, or an unknown joint name.
        """
        if isinstance(values, str):
            if values == "neutral":
                return self.neutral.copy()
            raise InvalidInput(
                f"{field}: '{values}' is not a posture; use 'neutral', a list or a table"
            )
        if isinstance(values, Mapping):
            q = self.neutral.copy()
            for joint, value in values.items():
                if joint not in self._joint_index:
                    raise JointNotFound(str(joint), self.joint_names)
                q[self._joint_index[joint]] = _finite(value, f"{field}.{joint}")
            return q
        try:
            q = np.array(values, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise InvalidInput(f"{field}: expected {self.nq} numbers, got {values!r}") from None
        if q.shape != (self.nq,):
            raise InvalidInput(
                f"{field}: expected {self.nq} values (one per joint of '{self.name}'), got {q.size}"
            )
        bad = np.flatnonzero(~np.isfinite(q))
        if bad.size:
            raise InvalidInput(
                f"{field}: value of joint '{self.joint_names[bad[0]]}' is {q[bad[0]]}, "
                "not a finite number"
            )
        return q

    def within_limits(self, q: np.ndarray, tol: float = 0.0) -> bool:
        """Whether every joint of ``q`` is within its limits (to ``tol``)."""
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def limit_violations(self, q: np.ndarray) -> dict[str, float]:
        """Joints outside their limits and by how much [rad or m]."""
        over = np.maximum(self.lower - q, q - self.upper)
        return {self.joint_names[i]: float(over[i]) for i in np.flatnonzero(over > 0.0)}

    # Kinematics ---------------------------------------------------------------------------

    def kinematics(self, q: npt.ArrayLike) -> Kinematics:
        """Forward kinematics and Jacobians at ``q`` (see :class:`Kinematics`)."""
        return Kinematics(self, np.asarray(q, dtype=float))

    def frame_position(self, q: npt.ArrayLike, frame: str) -> np.ndarray:
        """World position of a frame at posture ``q``, (3,) [m]."""
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self._query, np.asarray(q, dtype=float))
        return self._query.oMf[fid].translation.copy()

    def frame_rotation(self, q: npt.ArrayLike, frame: str) -> np.ndarray:
        """World orientation of a frame at posture ``q`` (columns = frame axes), (3, 3)."""
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self._query, np.asarray(q, dtype=float))
        return self._query.oMf[fid].rotation.copy()

    def center_of_mass(self, q: npt.ArrayLike) -> np.ndarray:
        """Whole-body centre of mass at ``q``, root link included, (3,) [m]."""
        com = pin.centerOfMass(self.model, self._query, np.asarray(q, dtype=float))
        moving = float(pin.computeTotalMass(self.model))
        root = self.model.inertias[0]
        return (moving * com + self.root_mass * root.lever) / (moving + self.root_mass)


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as stream:
            return tomllib.load(stream)
    except tomllib.TOMLDecodeError as exc:
        raise HumanModelError(f"{path}: malformed TOML: {exc}") from exc
    except OSError as exc:
        raise HumanModelError(f"{path}: cannot read: {exc.strerror}") from exc


def catalogue() -> dict[str, HumanSpec]:
    """The human models shipped in ``humans/``, by name."""
    specs = {}
    for path in sorted(data_dir("humans").glob("*.toml")):
        raw = _read_toml(path)
        kind = "dh" if "joints" in raw else "urdf"
        specs[path.stem] = HumanSpec(
            name=str(raw.get("name", path.stem)),
            description=str(raw.get("description", "")),
            source=path,
            kind=kind,
        )
    return specs


def _rotation_rpy(rpy: Sequence[float]) -> np.ndarray:
    return pin.rpy.rpyToMatrix(*(float(v) for v in rpy))


def _rotate_root(model: pin.Model, rotation: np.ndarray) -> None:
    """Premultiply everything attached to the universe by a fixed rotation, in place."""
    root = pin.SE3(rotation, np.zeros(3))
    for jid in range(1, model.njoints):
        if model.parents[jid] == 0:
            model.jointPlacements[jid] = root * model.jointPlacements[jid]
    for frame in model.frames:
        if frame.parentJoint == 0 and frame.name != "universe":
            frame.placement = root * frame.placement
    model.inertias[0] = model.inertias[0].se3Action(root)


def _weights_from_table(
    table: Mapping[str, Any], joint_names: Sequence[str], field: str
) -> tuple[np.ndarray, np.ndarray]:
    below = np.ones(len(joint_names))
    above = np.ones(len(joint_names))
    index = {n: i for i, n in enumerate(joint_names)}
    for joint, weight in table.items():
        if joint not in index:
            raise JointNotFound(joint, joint_names)
        lo, hi = _weight_pair(weight, f"{field}.{joint}")
        below[index[joint]], above[index[joint]] = lo, hi
    return below, above


def _weight_pair(weight: Any, field: str) -> tuple[float, float]:
    """A discomfort weight: a number, or ``[below, above]``; both must be >= 0."""
    if isinstance(weight, (list, tuple)):
        if len(weight) != 2:
            raise InvalidInput(f"{field}: a weight pair is [below, above], got {weight!r}")
        pair = (_finite(weight[0], field), _finite(weight[1], field))
    else:
        value = _finite(weight, field)
        pair = (value, value)
    if min(pair) < 0.0:
        raise InvalidInput(f"{field}: weights must be >= 0, got {weight!r}")
    return pair


def _load_urdf_spec(path: Path, raw: Mapping[str, Any]) -> Human:
    urdf_ref = str(raw.get("urdf", ""))
    if urdf_ref.startswith("example-robot-data:"):
        urdf = example_robot_data_file(urdf_ref.split(":", 1)[1])
    else:
        urdf = (path.parent / urdf_ref).resolve()
        if not urdf.is_file():
            raise HumanModelError(f"{path}: urdf '{urdf_ref}' does not exist ({urdf})")
    model = pin.buildModelFromUrdf(str(urdf))
    _rotate_root(model, _rotation_rpy(raw.get("root_rpy", [0.0, 0.0, 0.0])))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    for i, spec in enumerate(raw.get("frames", [])):
        field = f"frames.{i}"
        name, parent = spec.get("name"), spec.get("parent")
        parent_id = model.getFrameId(str(parent))
        if parent_id >= model.nframes:
            raise HumanModelError(f"{path}: {field}.parent: unknown link '{parent}'")
        parent_frame = model.frames[parent_id]
        xyz = np.array(spec.get("xyz", [0.0, 0.0, 0.0]), dtype=float)
        # Orient the frame like the world at q = 0: undo the link's world rotation there.
        placement = parent_frame.placement * pin.SE3(data.oMf[parent_id].rotation.T, xyz)
        model.addFrame(
            pin.Frame(str(name), parent_frame.parentJoint, parent_id, placement, pin.OP_FRAME)
        )
    names = tuple(model.names[1:])
    neutral = _neutral_from_table(raw.get("neutral", {}), names, model)
    segment_map = None
    if "segments" in raw:
        from posture.anthropometry import load_segment_map

        segment_map = load_segment_map(path.parent / str(raw["segments"]))
    below, above = _weights_from_table(
        raw.get("discomfort", {}).get("weights", {}), names, "discomfort.weights"
    )
    return Human(
        name=str(raw.get("name", path.stem)),
        model=model,
        neutral=neutral,
        weights_below=below,
        weights_above=above,
        segment_map=segment_map,
        description=str(raw.get("description", "")),
    )


def _neutral_from_table(
    table: Mapping[str, Any], names: Sequence[str], model: pin.Model
) -> np.ndarray:
    q = np.zeros(model.nq)
    index = {n: i for i, n in enumerate(names)}
    for joint, value in table.items():
        if joint not in index:
            raise JointNotFound(joint, names)
        q[index[joint]] = _finite(value, f"neutral.{joint}")
    return q


def _load_plain_urdf(path: Path) -> Human:
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise HumanModelError(f"{path}: cannot build a model from this URDF: {exc}") from exc
    q0 = np.clip(np.zeros(model.nq), model.lowerPositionLimit, model.upperPositionLimit)
    return Human(name=path.stem, model=model, neutral=q0, description=f"URDF {path.name}")


def _load_dh(path: Path) -> Human:
    from posture.anthropometry import Body, SegmentMap
    from posture.dh import load_dh_file

    dh = load_dh_file(path)
    reference = dh.reference
    segment_map = None
    if reference:
        body = Body(
            stature=float(reference["stature"]),
            mass=float(reference["mass"]),
            sex=str(reference["sex"]),
            name=dh.name,
        )
        segment_map = SegmentMap(segments=dict(dh.segments), reference=body, source=str(path))
    return Human(
        name=dh.name,
        model=dh.model,
        neutral=dh.neutral,
        weights_below=dh.weights_below,
        weights_above=dh.weights_above,
        segment_map=segment_map,
        description=dh.description,
    )


def _load_unscaled(name: str | Path) -> Human:
    path = Path(name)
    if path.suffix in (".urdf", ".toml") and path.exists():
        if path.suffix == ".urdf":
            return _load_plain_urdf(path)
        raw = _read_toml(path)
        return _load_dh(path) if "joints" in raw else _load_urdf_spec(path, raw)
    specs = catalogue()
    spec = specs.get(str(name))
    if spec is None:
        if path.suffix in (".urdf", ".toml"):
            raise HumanModelError(f"human model file '{name}' does not exist")
        raise UnknownHuman(str(name), list(specs) + list(_preset_names()))
    if spec.kind == "dh":
        return _load_dh(spec.source)
    return _load_urdf_spec(spec.source, _read_toml(spec.source))


def _preset_names() -> tuple[str, ...]:
    from posture.anthropometry import preset_names

    return preset_names()


def load_human(
    name: str | Path = "full_body",
    *,
    stature: float | None = None,
    mass: float | None = None,
    sex: str | None = None,
    percentile: float | None = None,
    preset: str | None = None,
) -> Human:
    """Load a human model, optionally scaled to a body.

    Args:
        name: A catalogue model (``"full_body"``, ``"iowa15"``), a population preset
            (``"female_p5"``, ``"male_p50"``, ``"male_p95"``, ...: full_body scaled), or a
            path to a URDF or to a DH-table TOML.
        stature: Body height [m].
        mass: Body mass [kg].
        sex: ``"male"`` or ``"female"`` (selects the de Leva 1996 proportions).
        percentile: Stature percentile (5, 50, 95) of ``sex``, instead of a stature.
        preset: A population preset name, instead of stature/mass/sex.

    Returns:
        The human. With any of the scaling arguments its segment lengths, masses, COMs and
        inertias follow de Leva 1996 (:mod:`posture.anthropometry`).

    Raises:
        UnknownHuman: Unknown name, with the valid choices.
        HumanModelError: The model file is missing or malformed.
        InvalidInput: A scaling argument is out of range.
    """
    from posture import anthropometry

    if str(name) in anthropometry.preset_names():
        preset, name = str(name), "full_body"
    human = _load_unscaled(name)
    if preset is None and all(v is None for v in (stature, mass, sex, percentile)):
        return human
    return scale_human(
        human, stature=stature, mass=mass, sex=sex, percentile=percentile, preset=preset
    )


def scale_human(
    human: Human,
    *,
    stature: float | None = None,
    mass: float | None = None,
    sex: str | None = None,
    percentile: float | None = None,
    preset: str | None = None,
) -> Human:
    """A copy of ``human`` scaled to a body (see :func:`load_human` for the arguments)."""
    from posture import anthropometry

    segment_map = human.segment_map
    if segment_map is None:
        raise HumanModelError(
            f"human '{human.name}' has no segment map, so it cannot be scaled; give its "
            "spec a 'segments' file (see humans/anthropometry/README.md)"
        )
    reference = segment_map.reference
    if preset is not None:
        if any(v is not None for v in (stature, mass, sex, percentile)):
            raise InvalidInput("preset: give a preset or stature/mass/sex/percentile, not both")
        target = anthropometry.preset(preset)
    else:
        target = anthropometry.body(
            stature=stature,
            mass=mass,
            sex=sex,
            percentile=percentile,
            reference=reference,
        )
    model = segment_map.scale(human.model, target)
    return Human(
        name=human.name,
        model=model,
        neutral=human.neutral,
        weights_below=human.weights_below,
        weights_above=human.weights_above,
        body=target,
        segment_map=segment_map,
        description=human.description,
    )
