"""Gains, limits and modes of the reach motion, and the task file's ``[motion]`` table.

:class:`MotionSettings` is frozen and validated when built: numbers must be finite (a bool
is not a number), the modes one of their choices (``AVOIDANCE``, ``JOINT_LIMITS``,
``OBSTACLE_SPEEDS``, each defined once by its ``Literal`` type), and errors name the field,
the value and what is valid. The equations are those of Khatib (1986).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, Literal, get_args

from posture.exceptions import InvalidInput, TaskFileError
from posture.goals.goal import as_vector

#: How the obstacles' FIRAS forces act (eq. 30 as written, or through the null space).
Avoidance = Literal["direct", "null_space"]
#: How the joint-limit forces of eqs. 27-29 act.
JointLimits = Literal["null_space", "direct"]
#: Whether the obstacles' push on the end effector is held to V_max (eq. 15).
ObstacleSpeed = Literal["limited", "free"]

AVOIDANCE: tuple[str, ...] = get_args(Avoidance)
JOINT_LIMITS: tuple[str, ...] = get_args(JointLimits)
OBSTACLE_SPEEDS: tuple[str, ...] = get_args(ObstacleSpeed)

#: The modes and their choices, in the order they are checked.
_CHOICES: dict[str, tuple[str, ...]] = {
    "avoidance": AVOIDANCE,
    "joint_limits": JOINT_LIMITS,
    "obstacle_speed": OBSTACLE_SPEEDS,
}
#: Fields that are not plain non-negative numbers.
_NOT_NUMBERS = frozenset({*_CHOICES, "record_every", "via"})
#: Numbers that must be > 0 (the other numbers must be >= 0).
_POSITIVE = frozenset(
    {
        "v_max",
        "k_p",
        "k_v",
        "rate",
        "duration",
        "eta",
        "joint_eta",
        "joint_rho_0",
        "max_acceleration",
        "goal_tolerance",
        "settle_speed",
        "stall_time",
        "via_tolerance",
    }
)


@dataclass(frozen=True)
class MotionSettings:
    """Gains and limits of the reach motion.

    Attributes:
        v_max: Speed limit V_max of the end effector (eq. 15) [m/s].
        k_p: Position gain k_p (eqs. 12-13) [1/s^2].
        k_v: Velocity gain k_v (eqs. 12-14) [1/s] (2 sqrt(k_p) is critically damped);
            k_v / rate must be <= 1.
        rate: Servo rate [Hz] (the paper's: 225 Hz); the integration step is 1 / rate.
        duration: Longest simulated time [s].
        eta: FIRAS gain of eq. 18 for the motion [m^4/s^2] (F* is an acceleration).
        rho_min: Distance from an obstacle's margin below which the FIRAS potential
            continues quadratically (finite forces) [m]. A lower bound: each run raises it
            to where the barrier's stiffness U'' stays within the integrator's reach,
            U''(rho_min) dt^2 <= 1 (:func:`~posture.motion.stable_rho_min`), so that a link
            that starts or is pushed close to an obstacle does not make the run diverge.
        joint_eta: Joint-limit gain of eqs. 27-28 [rad^3/s^2].
        joint_rho_0: Influence distance of the joint limits [rad or m].
        joint_rho_min: Quadratic continuation distance of the joint-limit barrier (a lower
            bound, raised like ``rho_min``); < ``joint_rho_0``.
        max_acceleration: Largest FIRAS acceleration |F*| of one PSP [m/s^2] (the
            deceleration ability that, with V_max, rho_0 must allow for, section 4): a link
            that starts deep in an influence region is pushed out, not flung.
        null_damping: Damping of the null-space motion k_null [1/s].
        rest_stiffness: Null-space attraction k_rest to the start posture [1/s^2].
        goal_tolerance: Goal reached when the end effector is this close [m] ...
        settle_speed: ... and slower than this [m/s]; also the speed under which the arm
            counts as stalled.
        stall_time: Window [s] over which the arm must have made progress.
        stall_progress: Progress toward the goal [m] below which a stalled arm (slower
            than ``settle_speed``) is in a local minimum.
        stall_ratio: The arm is also in a local minimum, however fast it moves, when over
            ``stall_time`` it came closer to its target by less than this fraction (< 1) of
            what the free servo would have covered (the integral of
            min(V_max, k_p / k_v |x_d - x|)): a hand that creeps along an obstacle, or
            whose self-motion wanders while the hand is held (section 8).
        via: Intermediate goals of the end effector, ((x, y, z), ...) [m], reached in
            order before the goal: the links between minima of the potential field that
            a higher-level planner supplies (section 8); the servo of eqs. 13-15 drives
            the end effector to each in turn, in a straight line at no more than V_max.
        via_tolerance: The servo turns to the next target when the end effector is this
            close to an intermediate goal [m] (it does not stop there).
        avoidance: ``"direct"`` (eq. 30: obstacle torques added as they are; the end
            effector deviates inside the regions of influence) or ``"null_space"`` (the
            FIRAS forces act through the end effector's null space only: the hand keeps
            its straight line and the rest of a redundant arm makes way; a link that
            cannot make way without moving the hand is then not protected).
        joint_limits: ``"null_space"`` (the joint-limit forces of eqs. 27-29 act through
            the self-motion as far as it reaches them, the rest directly: the end effector
            keeps its line and speed unless the reach itself drives a joint into its
            limit) or ``"direct"`` (eq. 30: all of them added to the torque, as the paper
            does for its non-redundant arm).
        obstacle_speed: ``"limited"`` (the part of the FIRAS forces that moves the end
            effector joins the desired velocity of eq. 14 and eq. 15 limits the sum: the
            end effector never exceeds V_max, inside the regions of influence too; the
            forces' null-space part, which moves the links but not the hand, is
            unchanged) or ``"free"`` (eq. 30 as written: the obstacles' forces are added
            to the limited F*_m, and they may push the hand faster than V_max). The two
            give the same torques wherever the obstacles' push keeps the desired speed
            under V_max. A moving obstacle that closes in faster than V_max can catch a
            hand that may not outrun it; the run then ends in ``"collision"``.
        max_condition: Largest eigenvalue ratio (>= 1) of J A^-1 J^T inverted exactly for
            Lambda; beyond it Lambda is damped (:func:`~posture.motion.kinetic_energy_matrix`),
            so that a reach toward the workspace boundary stalls instead of diverging.
        barrier_damping: Damping ratio zeta of the barriers (0: the paper's undamped
            potentials). A PSP closing in on an obstacle inside its region of influence,
            and a joint closing in on a limit inside its barrier, get the extra
            acceleration -2 zeta sqrt(U''(rho)) drho/dt (the critical damping, zeta = 1, of
            the barrier's local stiffness): the light distal segments, which the FIRAS and
            joint-limit forces accelerate as unit masses, otherwise ring between barriers.
        goal_fade: Distance from the goal [m] within which the obstacles' push on the end
            effector fades as (|x_d - x| / goal_fade)^2 (Ge and Cui 2000); 0 keeps the
            paper's field. A goal within a region of influence of a protected link is
            otherwise not the field's minimum, and the hand stops short of it (a local
            minimum where the goal's attraction, k_p |x_d - x| near it, meets the
            repulsion). The push's null-space share, which moves the links without
            moving the hand, still acts in full: the links keep clear as far as the
            self-motion can keep them; what it cannot shows as a ``"collision"``.
        record_every: Record one servo step in this many (an integer >= 1).

    Raises:
        InvalidInput: On construction, naming the field, the value and what is valid.
    """

    v_max: float = 0.3
    k_p: float = 25.0
    k_v: float = 10.0
    rate: float = 225.0
    duration: float = 10.0
    eta: float = 1e-4
    rho_min: float = 5e-3
    joint_eta: float = 0.005
    joint_rho_0: float = 0.15
    joint_rho_min: float = 0.01
    max_acceleration: float = 50.0
    null_damping: float = 5.0
    rest_stiffness: float = 0.0
    goal_tolerance: float = 2e-3
    settle_speed: float = 5e-3
    stall_time: float = 0.5
    stall_progress: float = 1e-3
    stall_ratio: float = 0.05
    via: tuple[tuple[float, float, float], ...] = ()
    via_tolerance: float = 0.03
    avoidance: Avoidance = "direct"
    joint_limits: JointLimits = "null_space"
    obstacle_speed: ObstacleSpeed = "limited"
    max_condition: float = 200.0
    barrier_damping: float = 0.0
    goal_fade: float = 0.0
    record_every: int = 1

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in _NOT_NUMBERS:
                continue
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidInput(f"{f.name}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise InvalidInput(f"{f.name}: {value} is not a finite number")
            if f.name in _POSITIVE and value <= 0.0:
                raise InvalidInput(f"{f.name}: must be > 0, got {value:g}")
            if value < 0.0:
                raise InvalidInput(f"{f.name}: must be >= 0, got {value:g}")
            object.__setattr__(self, f.name, float(value))
        for name, choices in _CHOICES.items():
            value = getattr(self, name)
            if not isinstance(value, str) or value not in choices:
                raise InvalidInput(f"{name}: {value!r} is not one of {', '.join(choices)}")
        object.__setattr__(self, "via", _points(self.via, "via"))
        if self.stall_ratio >= 1.0:
            raise InvalidInput(f"stall_ratio: must be < 1, got {self.stall_ratio:g}")
        if self.max_condition < 1.0:
            raise InvalidInput(f"max_condition: must be >= 1, got {self.max_condition:g}")
        every = self.record_every
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise InvalidInput(f"record_every: expected an integer >= 1, got {every!r}")
        if self.joint_rho_min >= self.joint_rho_0:
            raise InvalidInput(
                f"joint_rho_min: must be < joint_rho_0 = {self.joint_rho_0:g}, "
                f"got {self.joint_rho_min:g}"
            )
        if self.k_v / self.rate > 1.0:
            raise InvalidInput(
                f"k_v: {self.k_v:g} 1/s at {self.rate:g} Hz makes k_v dt > 1 (the velocity "
                "servo would overshoot); lower k_v or raise rate"
            )

    @property
    def dt(self) -> float:
        """Integration step 1 / rate [s]."""
        return 1.0 / self.rate


def _points(value: Any, name: str) -> tuple[tuple[float, float, float], ...]:
    """Validate a sequence of 3-D points (a task file's list of [x, y, z]) [m]."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise InvalidInput(f"{name}: expected a list of [x, y, z] points, got {value!r}")
    points = []
    for i, point in enumerate(value):
        vector = as_vector(point, 3, f"{name}: point {i}")
        points.append((float(vector[0]), float(vector[1]), float(vector[2])))
    return tuple(points)


def motion_settings_from_spec(
    spec: Mapping[str, Any] | None, field: str = "motion", source: str | None = None
) -> MotionSettings:
    """:class:`MotionSettings` from a task file's ``[motion]`` table (any of its fields).

    Args:
        spec: The table (``None``: the defaults).
        field: Its path in the file, prefixed to the errors' field names.
        source: The file, for the errors.

    Raises:
        TaskFileError: Naming ``motion.<key>`` (unknown fields list the valid ones).
    """
    if spec is None:
        return MotionSettings()
    if not isinstance(spec, Mapping):
        raise TaskFileError("expected a table", field=field, source=source)
    valid = [f.name for f in fields(MotionSettings)]
    for key in spec:
        if key not in valid:
            raise TaskFileError(
                f"unknown field; valid fields: {', '.join(valid)}",
                field=f"{field}.{key}",
                source=source,
            )
    try:
        return MotionSettings(**dict(spec))
    except InvalidInput as exc:
        key, _, message = str(exc).partition(": ")
        if key in valid and message:
            raise TaskFileError(message, field=f"{field}.{key}", source=source) from None
        raise TaskFileError(str(exc), field=field, source=source) from None
