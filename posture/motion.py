r"""Obstacle-aware reach motion in operational space (Khatib 1986, sections 2-4, 6, 7, 9).

The end effector of a human (or robot) arm is driven toward a goal point as a decoupled unit
mass (eq. 6) with the velocity-limited servo of eqs. 13-15,

.. math::

    \dot x_d = \frac{k_p}{k_v}(x_d - x), \quad
    \nu = \min\left(1, \frac{V_{max}}{\|\dot x_d\|}\right), \quad
    F^*_m = -k_v(\dot x - \nu \dot x_d),

so that outside the obstacles' regions of influence it travels in a straight line at no more
than V_max. The joint torques are eq. 30, Gamma = Gamma_motion + Gamma_obstacles +
Gamma_joint-limit:

- Gamma_motion (eq. 31) = J^T Lambda (F*_m - Jdot qdot) + b(q, qdot) + g(q): the operational
  space dynamics of eqs. 4-6, with Lambda = (J A^-1 J^T)^-1, mu = Jbar^T b - Lambda Jdot qdot,
  p = Jbar^T g, written in joint space (A from ``pin.crba``, b + g from
  ``pin.nonLinearEffects``). The task is the end effector's position (3 coordinates); an arm
  with more joints is redundant, and its null space (N^T = I - J^T Jbar^T, Khatib's
  dynamically consistent projection, an extension the 1986 paper only cites) gets a damping
  torque, N^T A (-k_null qdot - k_rest (q - q0)), so that the self-motion settles. Near a
  singular posture (the straight arm) Lambda is damped (:func:`kinetic_energy_matrix`).
- Gamma_obstacles (eqs. 18, 20, 23-25): every (protected link, primitive) pair within
  margin + rho_0 contributes J_m^T Lambda_m F* with F* = -dU/drho n the FIRAS force on the
  link's closest point m. Lambda_m is the effective mass of m along n,
  1 / (n^T J_m A^-1 J_m^T n) (the paper's eq. 20 writes Lambda(x); the PSP's own
  kinetic-energy matrix restricted to the force direction gives F* the meaning of an
  acceleration of the PSP and stays finite where J_m has rank < 3). |F*| is capped at
  ``max_acceleration`` (the deceleration ability rho_0 must allow for, section 4), and the
  barrier continues quadratically below the distance where its stiffness would outrun the
  integration step (:func:`stable_rho_min`). With ``avoidance = "null_space"`` the forces
  act through the end effector's null space only. With ``obstacle_speed = "limited"`` (the
  default) the part of them that moves the end effector goes through the velocity servo
  (below); ``"free"`` adds them all to eq. 30 as the paper does. With ``barrier_damping``
  a PSP closing in on an obstacle is also damped, at that ratio of the critical damping of
  the barrier's local stiffness (and so is a joint closing in on a limit).
- Gamma_joint-limit (eqs. 27-29): joint forces gamma_i of
  :class:`posture.costs.JointLimitBarrier`, each on its own joint (Gamma_i = m_i gamma_i,
  m_i = 1 / (A^-1)_ii the joint's effective inertia, so that gamma is the acceleration the
  force gives the joint and one gain suits a human arm and a robot). With
  ``joint_limits = "null_space"`` (the default) they are first a task of the null space:
  null-space torques N^T A z give the barrier joints the accelerations gamma as far as
  the self-motion can, and the end effector does not feel them; only what the
  self-motion cannot do (a joint the reach itself drives into its limit) is applied as
  eq. 30's direct torque, and the end effector yields (it may stop short of the goal: a
  local minimum). ``"direct"`` adds them all to eq. 30 as the paper does.

Why not A gamma (the barrier accelerations mapped through the whole mass matrix): that
torque gives the barrier joint its acceleration while holding every other joint still, so
the end effector gets J gamma in full. In a reach from ``full_body``'s neutral posture the
wrist's barrier pushed the hand forward along its path that way (up to +1.1 m/s^2 along
the velocity), and the velocity servo, correcting at the rate k_v, let the speed reach
1.47 V_max. The joint's own force lets the rest of the arm take its reaction: in the same
postures it moved the hand 3 times less, and against its velocity. A gamma is also no
potential's gradient: it kept the self-motion of limit-bound arms going (the hand wandered
away from the goal for seconds).

At a fixed servo rate the decoupling of eq. 6 is made to hold over each servo period: the
step ends at q+ = q + dt qdot+ (semi-implicit Euler), where the end effector's velocity is
J(q+) qdot+, so eq. 31 uses J+ = J(q+) (predicted with the last step's acceleration) and
the period's mean Jdot qdot, (J+ - J) qdot / dt; with J and the instantaneous Jdot qdot the
velocity servo integrated an O(dt) error into a speed 0.2-0.5 % above V_max. Then
xdot+ = (1 - k_v dt) xdot + k_v dt v, a convex combination (k_v dt <= 1) of the velocity
and a desired velocity v of norm <= V_max (v = nu xdot_d outside the regions of influence,
and inside them too with ``obstacle_speed = "limited"``, below), and the speed cannot
exceed V_max (up to the prediction of q+, and to the damping of Lambda near a singularity).
Where the accelerations change fast from one step to the next (a stiff FIRAS force, a
joint-limit barrier stopping a light segment, a violent self-motion), q+ predicted with the
last step's acceleration misses, and so does the decoupling: the null-space avoidance under
the table of ``reach_under_table`` (joints at 5-10 rad/s) took the hand to 1.034 V_max. The
step is then recomputed at the q+ of its own accelerations (a fixed point, since q+ moves by
dt^2 times the change of the accelerations) until the hand's velocity at q+ can miss by no
more than 3e-5 m/s; the free reaches take 1.2 evaluations of the torques per step.

Inside the regions of influence eq. 30 adds Gamma_obstacles to the speed-limited
Gamma_motion, and the paper's hand keeps V_max "except ... when it is inside the repulsive
potential field regions of influence" (section 3): balls crossing the arm's path at 0.15,
0.3 and 0.6 m/s pushed it to 1.07, 1.7 and 2.9 V_max. With ``obstacle_speed = "limited"``
(the default) V_max holds there too. Gamma_obstacles splits, as any torque does, into J^T
Lambda a_O, with a_O = J A^-1 Gamma_obstacles the acceleration it gives the end effector
(the obstacles' F* of eq. 9 as the decoupled unit mass of eq. 6 feels it, wherever the PSPs
are), and N^T Gamma_obstacles, which moves the links and leaves the hand alone and acts as
it is. Eq. 30 then reads F*_m + a_O = -k_v (xdot - v) with v = nu xdot_d + a_O / k_v, a
velocity servo the way eq. 13 reads eq. 12, and eq. 15's limit applies to the end effector's
whole desired velocity: v <- min(1, V_max / |v|) v. Where the push keeps |v| <= V_max
nothing changes; beyond, v keeps its direction (the free path's shape) and loses its excess
speed. The goal term is limited first, as in eq. 15: limiting xdot_d + a_O / k_v instead
would let the goal's unlimited attraction (k_p / k_v times the distance, 1.25 m/s half a
metre away) outweigh the obstacles, and the arm passed a static ball and the balls crossing
at 0.15 and 0.3 m/s at 6-16 mm instead of 11-26 mm. The hand's reaction to an obstacle is
then the velocity servo's: it turns within about 1 / k_v, travelling about V_max / k_v (3 cm
at the defaults) meanwhile, which rho_0 must allow for (section 4). An obstacle that closes
in faster than V_max can catch a hand that may not outrun it, and the links' null-space
repulsion cannot move the hand: the run then stops at the first contact of a protected link,
with status ``"collision"`` and a message that says so (with ``"free"`` the FIRAS forces may
throw the hand clear, faster than V_max; the same status reports a contact in either mode).

Local minima (section 8). The field has them wherever the repulsion on the hand and its
links balances the goal's attraction: in front of a wall between the hand and the goal
(the near wall of ``reach_into_box``, the shelf board above the hanging hand in
``reach_past_shelf_edge``), and short of a goal that lies inside a region of influence of
a protected link (the hand 6 cm under the table top of ``reach_under_table``, 2 cm beyond
its margin, with rho_0 = 10 cm). The run reports them as ``"local_minimum"``, with the
obstacle and link that hold the hand (or the joints at their limits) in the message, when
over ``stall_time`` the hand either stands still (slower than ``settle_speed``, less than
``stall_progress`` closer) or came closer by less than ``stall_ratio`` of what the free
servo would have covered: a hand that creeps along an obstacle, or is held while the
self-motion wanders, stalls too. The paper leaves the way around them to a higher-level
planner ("linking the absolute minima"); this module does not plan. The planner's output
can be given as intermediate goals (``via``): the servo of eqs. 13-15 drives the end
effector to each in turn and turns to the next within ``via_tolerance`` of it. A goal
inside a region of influence is made the field's minimum by ``goal_fade``: the obstacles'
push on the end effector fades near the goal by the factor (|x_d - x| / goal_fade)^2 of
Ge and Cui's (2000) repulsive potential, clipped to 1 beyond goal_fade (their extra pull
toward the goal is left out), while the push's null-space share, which moves the links and
not the hand, acts in full. The catalogue tasks' ``[motion]`` tables give both where their
goals need them.

Joints outside the moving set are locked (their rows of the dynamics are dropped). The
equations are integrated with semi-implicit Euler at a fixed servo rate (225 Hz, the paper's),
obstacles may move (their poses are evaluated at the simulation time), and the run stops when
the goal is reached, when the arm stalls short of its target (a local minimum, reported
rather than looped on), when a protected link touches an obstacle, at the time limit, or on
Ctrl-C (what was computed is kept).
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from scipy.linalg import cho_factor, cho_solve

from posture.costs.joint_limit_barrier import JointLimitBarrier
from posture.exceptions import InvalidInput, PostureError, TaskFileError
from posture.goals.goal import as_vector
from posture.humans import Human, Kinematics
from posture.obstacles.body_links import default_links
from posture.obstacles.compound import Obstacle
from posture.obstacles.links import Link, LinkSet
from posture.obstacles.potentials import firas

#: Ways the run can end.
STATUSES = ("reached", "local_minimum", "collision", "timeout", "diverged", "interrupted")
AVOIDANCE = ("direct", "null_space")
JOINT_LIMITS = ("null_space", "direct")
OBSTACLE_SPEEDS = ("limited", "free")
#: Largest number of evaluations of one servo step's torques (:meth:`_Simulation._servo`).
_PREDICTIONS = 4
#: Error of the end effector's velocity at the end of a step [m/s] that a missed
#: prediction of the step's end posture may cause before the step is recomputed.
_PREDICTION_TOLERANCE = 3e-5
#: Damping of the null-space joint-limit task: a barrier joint the self-motion moves less
#: than this (per unit of its own acceleration) is left to the direct torque of eq. 30.
_NULL_DAMPING = 0.1


@dataclass(frozen=True)
class MotionSettings:
    """Gains and limits of the reach motion.

    Attributes:
        v_max: Speed limit V_max of the end effector (eq. 15) [m/s].
        k_p: Position gain k_p (eqs. 12-13) [1/s^2].
        k_v: Velocity gain k_v (eqs. 12-14) [1/s] (2 sqrt(k_p) is critically damped).
        rate: Servo rate [Hz] (the paper's: 225 Hz); the integration step is 1 / rate.
        duration: Longest simulated time [s].
        eta: FIRAS gain of eq. 18 for the motion [m^4/s^2] (F* is an acceleration).
        rho_min: Distance from an obstacle's margin below which the FIRAS potential
            continues quadratically (finite forces) [m]. A lower bound: each run raises it
            to where the barrier's stiffness U'' stays within the integrator's reach,
            U''(rho_min) dt^2 <= 1 (:func:`stable_rho_min`), so that a link that starts
            or is pushed close to an obstacle does not make the simulation diverge.
        joint_eta: Joint-limit gain of eqs. 27-28 [rad^3/s^2].
        joint_rho_0: Influence distance of the joint limits [rad or m].
        joint_rho_min: Quadratic continuation distance of the joint-limit barrier (a lower
            bound, raised like ``rho_min``).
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
            ``stall_time`` it came closer to its target by less than this fraction of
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
            cannot make way without moving the hand is then not protected). On the
            catalogue's obstacle tasks the self-motion that makes way is violent (the light
            wrist and forearm at 5-10 rad/s, 2 rad/s in the free reach); into the box, with
            undamped barriers, it drove joints past their limits. Those tasks use
            ``"direct"`` with ``goal_fade``.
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
        max_condition: Largest eigenvalue ratio of J A^-1 J^T inverted exactly for Lambda;
            beyond it Lambda is damped (:func:`kinetic_energy_matrix`), so that a reach
            toward the workspace boundary stalls instead of diverging.
        barrier_damping: Damping ratio zeta of the barriers (0: the paper's undamped
            potentials). A PSP closing in on an obstacle inside its region of influence,
            and a joint closing in on a limit inside its barrier, get the extra
            acceleration -2 zeta sqrt(U''(rho)) drho/dt (the critical damping, zeta = 1, of
            the barrier's local stiffness): the light distal segments, which the FIRAS and
            joint-limit forces accelerate as unit masses, otherwise ring between barriers
            at several rad/s, the end effector held still.
        goal_fade: Distance from the goal [m] within which the obstacles' push on the end
            effector fades as (|x_d - x| / goal_fade)^2 (Ge and Cui 2000); 0 keeps the
            paper's field. A goal within a region of influence of a protected link is
            otherwise not the field's minimum, and the hand stops short of it (a local
            minimum where the goal's attraction, k_p |x_d - x| near it, meets the
            repulsion). The push's null-space share, which moves the links without
            moving the hand, still acts in full: the links keep clear as far as the
            self-motion can keep them; what it cannot shows as a ``"collision"``.
        record_every: Record one servo step in this many.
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
    avoidance: str = "direct"
    joint_limits: str = "null_space"
    obstacle_speed: str = "limited"
    max_condition: float = 200.0
    barrier_damping: float = 0.0
    goal_fade: float = 0.0
    record_every: int = 1

    def __post_init__(self) -> None:
        positive = (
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
        )
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("avoidance", "joint_limits", "obstacle_speed", "record_every", "via"):
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidInput(f"{f.name}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise InvalidInput(f"{f.name}: {value} is not a finite number")
            if f.name in positive and value <= 0.0:
                raise InvalidInput(f"{f.name}: must be > 0, got {value:g}")
            if value < 0.0:
                raise InvalidInput(f"{f.name}: must be >= 0, got {value:g}")
            object.__setattr__(self, f.name, float(value))
        if self.avoidance not in AVOIDANCE:
            raise InvalidInput(
                f"avoidance: '{self.avoidance}' is not one of {', '.join(AVOIDANCE)}"
            )
        if self.joint_limits not in JOINT_LIMITS:
            raise InvalidInput(
                f"joint_limits: '{self.joint_limits}' is not one of {', '.join(JOINT_LIMITS)}"
            )
        if self.obstacle_speed not in OBSTACLE_SPEEDS:
            raise InvalidInput(
                f"obstacle_speed: {self.obstacle_speed!r} is not one of "
                f"{', '.join(OBSTACLE_SPEEDS)}"
            )
        object.__setattr__(self, "via", _points(self.via, "via"))
        if self.stall_ratio >= 1.0:
            raise InvalidInput(f"stall_ratio: must be < 1, got {self.stall_ratio:g}")
        if self.max_condition < 1.0:
            raise InvalidInput(f"max_condition: must be >= 1, got {self.max_condition:g}")
        if not isinstance(self.record_every, int) or self.record_every < 1:
            raise InvalidInput(f"record_every: expected an integer >= 1, got {self.record_every!r}")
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
    """Validate a sequence of 3-D points (a task file's list of [x, y, z])."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise InvalidInput(f"{name}: expected a list of [x, y, z] points, got {value!r}")
    points = []
    for i, point in enumerate(value):
        vector = as_vector(point, 3, f"{name}: point {i}")
        points.append((float(vector[0]), float(vector[1]), float(vector[2])))
    return tuple(points)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A time-stamped reach motion (the output of :func:`simulate_reach`).

    Attributes:
        human: Model name.
        frame: End-effector frame.
        goal: Goal position x_d, (3,) [m].
        joint_names: Joint names in q order.
        active_joints: Joints that moved (the others were locked).
        times: Sample times, (k,) [s].
        q: Postures, (k, nq) [rad or m].
        velocity: Joint velocities, (k, nq) [rad/s or m/s] (0 for locked joints).
        torques: Joint torques Gamma of eq. 30 of the active joints, (k, n_active) [N m].
        end_effector: End-effector positions, (k, 3) [m].
        speed: End-effector speeds, (k,) [m/s].
        obstacle_names: Names of the obstacles, in the columns of ``clearance``.
        clearance: Smallest distance of a protected link to each obstacle, (k, n_obst) [m].
        status: How the run ended, one of ``STATUSES``.
        message: A sentence on the outcome.
        settings: The settings used.
        obstacles: Task-file tables of the obstacles (as far as they can be written).
        limits: (lower, upper) joint limits, (2, nq), to check postures against.
    """

    human: str
    frame: str
    goal: np.ndarray
    joint_names: tuple[str, ...]
    active_joints: tuple[str, ...]
    times: np.ndarray
    q: np.ndarray
    velocity: np.ndarray
    torques: np.ndarray
    end_effector: np.ndarray
    speed: np.ndarray
    obstacle_names: tuple[str, ...]
    clearance: np.ndarray
    status: str
    message: str
    settings: MotionSettings
    obstacles: tuple[dict[str, Any], ...] = ()
    limits: np.ndarray = field(default_factory=lambda: np.zeros((2, 0)))

    # Checks ------------------------------------------------------------------------------

    @property
    def reached(self) -> bool:
        """Whether the end effector reached the goal."""
        return self.status == "reached"

    @property
    def final_error(self) -> float:
        """Distance of the last end-effector position to the goal [m]."""
        return float(np.linalg.norm(self.end_effector[-1] - self.goal))

    @property
    def duration(self) -> float:
        """Simulated time [s]."""
        return float(self.times[-1]) if self.times.size else 0.0

    @property
    def max_speed(self) -> float:
        """Highest end-effector speed [m/s]."""
        return float(self.speed.max()) if self.speed.size else 0.0

    def min_clearance(self) -> dict[str, float]:
        """Smallest protected-link distance to each obstacle over the motion [m]."""
        return {
            name: float(self.clearance[:, i].min()) if self.clearance.size else math.inf
            for i, name in enumerate(self.obstacle_names)
        }

    def limits_held(self, tol: float = 1e-9) -> bool:
        """Whether every posture is within the joint limits (to ``tol``)."""
        lower, upper = self.limits
        return bool(np.all(self.q >= lower - tol) and np.all(self.q <= upper + tol))

    def path_deviation(self) -> float:
        """Largest distance of the end effector from the straight line start -> goal [m].

        With intermediate goals (``settings.via``), from the polyline start -> via -> goal.
        """
        corners = [self.end_effector[0], *map(np.asarray, self.settings.via), self.goal]
        nearest = np.full(len(self.end_effector), np.inf)
        for start, end in zip(corners[:-1], corners[1:], strict=True):
            axis = end - start
            length = float(np.linalg.norm(axis))
            rel = self.end_effector - start
            if length < 1e-12:
                gap = np.linalg.norm(rel, axis=1)
            else:
                u = axis / length
                along = np.clip(rel @ u, 0.0, length)
                gap = np.linalg.norm(rel - along[:, None] * u, axis=1)
            nearest = np.minimum(nearest, gap)
        return float(nearest.max())

    def check(self, speed_tolerance: float = 0.02) -> list[str]:
        """Problems of the motion, as sentences (empty when it is sound).

        Args:
            speed_tolerance: Allowed relative excess of the speed over V_max (integration).
        """
        problems = []
        if not self.reached:
            problems.append(f"goal not reached ({self.status}): {self.message}")
        v_max = self.settings.v_max
        if self.max_speed > v_max * (1.0 + speed_tolerance):
            problems.append(f"end-effector speed {self.max_speed:.4g} m/s exceeds V_max {v_max:g}")
        for name, value in self.min_clearance().items():
            if value <= 0.0:
                problems.append(f"a protected link touched obstacle '{name}' ({value:.3g} m)")
        if not self.limits_held():
            problems.append("a joint left its limits")
        return problems

    # JSON --------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready mapping (SI units, q in joint order)."""
        return {
            "format": "posture.motion/1",
            "human": self.human,
            "frame": self.frame,
            "goal": self.goal.tolist(),
            "joint_names": list(self.joint_names),
            "active_joints": list(self.active_joints),
            "status": self.status,
            "message": self.message,
            "settings": asdict(self.settings),
            "obstacle_names": list(self.obstacle_names),
            "obstacles": list(self.obstacles),
            "limits": self.limits.tolist(),
            "times": self.times.tolist(),
            "q": self.q.tolist(),
            "velocity": self.velocity.tolist(),
            "torques": self.torques.tolist(),
            "end_effector": self.end_effector.tolist(),
            "speed": self.speed.tolist(),
            "clearance": self.clearance.tolist(),
        }

    def to_json(self, path: str | Path | None = None, indent: int | None = None) -> str:
        """The trajectory as JSON text; also written to ``path`` if given."""
        text = json.dumps(self.to_dict(), indent=indent)
        if path is not None:
            Path(path).write_text(text)
        return text

    @classmethod
    def from_dict(cls, raw: dict[str, Any]) -> Trajectory:
        """Rebuild a trajectory from :meth:`to_dict`.

        Raises:
            InvalidInput: If a field is missing or malformed.
        """
        try:
            n_obst = len(raw["obstacle_names"])
            k = len(raw["times"])
            return cls(
                human=str(raw["human"]),
                frame=str(raw["frame"]),
                goal=np.array(raw["goal"], dtype=float),
                joint_names=tuple(raw["joint_names"]),
                active_joints=tuple(raw["active_joints"]),
                times=np.array(raw["times"], dtype=float),
                q=np.array(raw["q"], dtype=float).reshape(k, -1),
                velocity=np.array(raw["velocity"], dtype=float).reshape(k, -1),
                torques=np.array(raw["torques"], dtype=float).reshape(k, -1),
                end_effector=np.array(raw["end_effector"], dtype=float).reshape(k, 3),
                speed=np.array(raw["speed"], dtype=float),
                obstacle_names=tuple(raw["obstacle_names"]),
                clearance=np.array(raw["clearance"], dtype=float).reshape(k, n_obst),
                status=str(raw["status"]),
                message=str(raw["message"]),
                settings=MotionSettings(**raw["settings"]),
                obstacles=tuple(raw.get("obstacles", ())),
                limits=np.array(raw["limits"], dtype=float).reshape(2, -1),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InvalidInput(f"not a posture motion trajectory: {exc!r}") from None

    @classmethod
    def from_json(cls, source: str | Path) -> Trajectory:
        """Read a trajectory from JSON text or a file path."""
        text = str(source)
        if not text.lstrip().startswith("{"):
            text = Path(source).read_text()
        try:
            raw = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InvalidInput(f"trajectory JSON is malformed: {exc}") from None
        return cls.from_dict(raw)


def motion_settings_from_spec(
    spec: Mapping[str, Any] | None, field: str = "motion", source: str | None = None
) -> MotionSettings:
    """:class:`MotionSettings` from a task file's ``[motion]`` table (any of its fields).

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


def simulate_reach(
    human: Human,
    frame: str,
    goal: npt.ArrayLike,
    *,
    q0: npt.ArrayLike | None = None,
    joints: Sequence[str] | None = None,
    obstacles: Sequence[Obstacle] = (),
    links: Sequence[Link] | None = None,
    settings: MotionSettings | None = None,
) -> Trajectory:
    """Simulate the paper's reach motion of ``frame`` to ``goal`` (see the module docstring).

    Args:
        human: The human or robot.
        frame: End-effector frame.
        goal: Goal position x_d in the world, (3,) [m].
        q0: Start posture (default the neutral one), at rest; within the joint limits.
        joints: Joints that move (default: the frame's chain from the model root); the
            others are locked.
        obstacles: Obstacles (may move); each one's ``margin``, ``rho_0`` and ``links``
            apply, its ``eta`` does not (``settings.eta`` does).
        links: The capsules (default: the human's links, :func:`human_links`, that the
            moving joints displace; robots must give theirs, :func:`chain_links`).
        settings: Gains and limits.

    Returns:
        The :class:`Trajectory`; a stalled or timed-out run, or one stopped by a protected
        link's contact with an obstacle, is reported in its ``status``, never raised.

    Raises:
        InvalidInput: Bad goal, start posture, joints or links.
    """
    settings = settings or MotionSettings()
    sim = _Simulation(human, frame, goal, q0, joints, tuple(obstacles), links, settings)
    return sim.run()


def simulate_task(
    task: Any,
    obstacles: Sequence[Obstacle] | None = None,
    links: Sequence[Link] | None = None,
    settings: MotionSettings | None = None,
) -> Trajectory:
    """The reach motion of a task's first position (or pose) goal from its initial posture.

    The task's active joints move; its obstacles and links (``task.obstacles``,
    ``task.links`` when the task has them) apply unless ``obstacles`` or ``links`` is given.

    Raises:
        InvalidInput: If the task has no position or pose goal.
    """
    goal = next((g for g in task.goals if g.kind in ("position", "pose")), None)
    if goal is None:
        kinds = sorted({g.kind for g in task.goals})
        has = f"; the task has {', '.join(kinds)} goals only" if kinds else ""
        raise InvalidInput(
            "goals: the reach motion needs a position or pose goal (its frame moves to its "
            f"target){has}, which the operational-space servo does not drive (a look-at "
            "goal is solved as a posture, with `posture solve`)"
        )
    if obstacles is None:
        obstacles = tuple(getattr(task, "obstacles", ()) or ())
    if links is None:
        links = getattr(task, "links", None)
    active = tuple(task.human.joint_names[i] for i in task.active)
    return simulate_reach(
        task.human,
        goal.frame,
        goal.target,
        q0=task.initial,
        joints=active,
        obstacles=obstacles,
        links=links,
        settings=settings,
    )


def load_motion_task(path: str | Path) -> tuple[Any, MotionSettings]:
    """A task file (or a catalogue task by name) and the settings of its ``[motion]`` table.

    Raises:
        TaskFileError: If the file or its ``[motion]`` table is invalid.
    """
    import tomllib

    from posture.task import Task, resolve_task_path

    file = resolve_task_path(path)
    task = Task.from_toml(file)
    with open(file, "rb") as stream:  # Task.from_toml has checked that it parses
        table = tomllib.load(stream).get("motion")
    return task, motion_settings_from_spec(table, source=str(file))


def simulate_task_file(
    path: str | Path, settings: MotionSettings | None = None
) -> tuple[Any, Trajectory]:
    """Load a task file (or a catalogue task by name) and simulate its reach motion.

    Args:
        path: Task file, or the name of a catalogue task.
        settings: Gains and limits; default: the file's ``[motion]`` table.

    Returns:
        The :class:`~posture.task.Task` and its :class:`Trajectory`.

    Raises:
        TaskFileError: If the file or its ``[motion]`` table is invalid.
        InvalidInput: If the task has no position or pose goal.
    """
    task, own = load_motion_task(path)
    return task, simulate_task(task, settings=settings or own)


def _firas_stiffness(rho: float, rho_0: float, eta: float, rho_min: float) -> float:
    """U'' of eq. 17 at rho (its constant below ``rho_min``, 0 beyond rho_0)."""
    if rho >= rho_0:
        return 0.0
    rho = max(rho, rho_min)
    return eta * (1.0 / rho**4 + 2.0 * (1.0 / rho - 1.0 / rho_0) / rho**3)


def stable_rho_min(eta: float, rho_0: float, dt: float) -> float:
    """Smallest distance at which the barrier of eq. 17 is soft enough for step ``dt``.

    The stiffness of U = eta/2 (1/rho - 1/rho_0)^2 is
    U'' = eta (1/rho^4 + 2 (1/rho - 1/rho_0) / rho^3), decreasing in rho; semi-implicit Euler
    is stable for U'' dt^2 < 4, and this returns the rho with U'' dt^2 = 1 (0 if even
    rho_0 is stiffer; then the caller's own lower bound applies).

    Args:
        eta: Gain (of an acceleration field: [m^4/s^2], or [rad^3/s^2] for joint limits).
        rho_0: Influence distance.
        dt: Integration step [s].
    """

    def excess(rho: float) -> float:
        gap = 1.0 / rho - 1.0 / rho_0
        return eta * (1.0 / rho**4 + 2.0 * gap / rho**3) * dt * dt - 1.0

    lo, hi = 1e-9 * rho_0, rho_0
    if excess(hi) >= 0.0:
        return 0.0
    for _ in range(100):
        mid = math.sqrt(lo * hi)
        if excess(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


def kinetic_energy_matrix(
    inverse: npt.ArrayLike, max_condition: float = 200.0
) -> tuple[np.ndarray, np.ndarray]:
    """Lambda = (J A^-1 J^T)^-1 of eq. 4, damped where J A^-1 J^T is near singular.

    Near a singular posture (the straight arm) Lambda grows without bound along the
    direction the end effector can hardly move in, and so would the torques of a finite
    F* there. Eigenvalues l of J A^-1 J^T below l_max / ``max_condition`` are inverted
    with the damping of damped least squares, l / (l^2 + lambda^2), lambda^2 = l_0^2 - l^2
    (so l / l_0^2: continuous at l_0, 0 in a lost direction); elsewhere Lambda is exact.

    Args:
        inverse: J A^-1 J^T, (m, m) [1/kg].
        max_condition: Largest eigenvalue ratio inverted exactly.

    Returns:
        The damped Lambda and the exact pseudo-inverse (for the null-space projector),
        both (m, m) [kg].
    """
    values, vectors = np.linalg.eigh(np.asarray(inverse, dtype=float))
    top = float(values.max()) if values.size else 0.0
    if top <= 0.0:
        zero = np.zeros_like(vectors)
        return zero, zero
    values = np.maximum(values, 0.0)
    floor = top / max_condition
    damped = np.where(values >= floor, 1.0 / np.maximum(values, floor), values / floor**2)
    exact = np.where(values > 1e-12 * top, 1.0 / np.maximum(values, 1e-12 * top), 0.0)
    return (vectors * damped) @ vectors.T, (vectors * exact) @ vectors.T


@dataclass(frozen=True)
class _Contact:
    """A protected link touching an obstacle (the run stops there).

    Attributes:
        obstacle: Index of the obstacle.
        link: Link name.
        point: The link's closest point (on its axis), world, (3,) [m].
        depth: Signed clearance, <= 0 [m].
    """

    obstacle: int
    link: str
    point: np.ndarray
    depth: float


class _Simulation:
    """One run of the reach motion (state and the servo loop)."""

    def __init__(
        self,
        human: Human,
        frame: str,
        goal: npt.ArrayLike,
        q0: npt.ArrayLike | None,
        joints: Sequence[str] | None,
        obstacles: tuple[Obstacle, ...],
        links: Sequence[Link] | None,
        settings: MotionSettings,
    ):
        self.human = human
        self.model = human.model
        self.data = human.model.createData()
        self.frame = frame
        self.frame_id = human.frame_id(frame)
        self.goal = as_vector(goal, 3, "goal")
        self.settings = settings
        # The servo's targets: the intermediate goals in order, then the goal.
        self.targets = tuple(np.array(p, dtype=float) for p in settings.via) + (self.goal,)
        self.leg = 0
        self.target = self.targets[0]
        q = human.neutral.copy() if q0 is None else human.posture(q0, "q0")
        if not human.within_limits(q, tol=1e-9):
            bad = ", ".join(f"{j} by {v:.3g}" for j, v in human.limit_violations(q).items())
            raise InvalidInput(f"q0: the start posture violates joint limits ({bad})")
        self.q = q
        if joints is None:
            active = list(human.chain(frame))
        else:
            if isinstance(joints, str):
                raise InvalidInput(f"joints: expected a list of joint names, got {joints!r}")
            active = sorted({human.joint_index(j) for j in joints})
        active = [i for i in active if human.upper[i] > human.lower[i]]
        if not active:
            raise InvalidInput(f"joints: no joint with a range moves frame '{frame}'")
        self.active = np.array(active, dtype=int)
        jac = human.kinematics(q).jacobian(self.frame_id)[:3, self.active]
        if not np.any(jac):
            raise InvalidInput(f"joints: none of the moving joints moves frame '{frame}'")
        for i, obstacle in enumerate(obstacles):
            if not isinstance(obstacle, Obstacle):
                raise InvalidInput(
                    f"obstacles.{i}: expected an Obstacle, got {type(obstacle).__name__}"
                )
            if settings.rho_min >= obstacle.rho_0:
                raise InvalidInput(
                    f"rho_min: {settings.rho_min:g} must be < rho_0 = {obstacle.rho_0:g} of "
                    f"obstacle '{obstacle.name}'"
                )
        self.obstacles = obstacles
        self.rho_min = tuple(
            max(settings.rho_min, stable_rho_min(settings.eta, o.rho_0, settings.dt))
            for o in obstacles
        )
        self.links, self.protected = self._links(links)
        self._check_start()
        names = [human.joint_names[i] for i in self.active]
        self.barrier = JointLimitBarrier(
            eta=settings.joint_eta,
            rho_0=settings.joint_rho_0,
            rho_min=max(
                settings.joint_rho_min,
                min(
                    stable_rho_min(settings.joint_eta, settings.joint_rho_0, settings.dt),
                    0.5 * settings.joint_rho_0,
                ),
            ),
            joints=names,
        ).bind(human, q)
        # Khatib's barrier (eqs. 27-29) is singular on a limit, and a joint that starts on
        # one (the straight elbows and knees of full_body's neutral posture) would be kicked
        # off it faster than V_max allows: such joints start the influence distance rho_0
        # inside their range, at rest, where the barrier force vanishes.
        margin = settings.joint_rho_0
        a = self.active
        lo, hi = human.lower[a], human.upper[a]
        inside = np.clip(
            self.q[a],
            np.minimum(lo + margin, 0.5 * (lo + hi)),
            np.maximum(hi - margin, 0.5 * (lo + hi)),
        )
        self.q = self.q.copy()
        self.q[a] = inside
        self._qdd = np.zeros(a.size)  # the last step's joint accelerations
        self._contact: _Contact | None = None  # of the last step's posture

    def _check_start(self) -> None:
        kin = self.human.kinematics(self.q)
        for obstacle, protected in zip(self.obstacles, self.protected, strict=True):
            for found in self.links.distances(kin, obstacle, 0.0, None, protected):
                if found.distance <= 0.0:
                    raise InvalidInput(
                        f"q0: link '{found.link}' starts inside obstacle '{obstacle.name}' "
                        f"({found.distance * 1e3:.1f} mm); start the motion clear of it"
                    )

    def _links(self, links: Sequence[Link] | None) -> tuple[LinkSet, tuple[tuple[int, ...], ...]]:
        human = self.human
        if not self.obstacles:
            return LinkSet(human, () if links is None else links), ()
        if links is None:
            candidates = LinkSet(human, default_links(human))
            kin = human.kinematics(self.q)
            moved = [
                link
                for i, link in enumerate(candidates.links)
                if np.any(candidates.capsule(kin, i).start_jacobian[:, self.active])
                or np.any(candidates.capsule(kin, i).end_jacobian[:, self.active])
            ]
            link_set = LinkSet(human, moved)
            protected = []
            for i, obstacle in enumerate(self.obstacles):
                names = obstacle.links
                if names is not None:
                    for name in names:
                        candidates.index(name, f"obstacles.{i} ('{obstacle.name}').links")
                    chosen = tuple(link_set.index(n) for n in names if n in link_set.names)
                else:
                    chosen = tuple(range(len(link_set)))
                protected.append(chosen)
            return link_set, tuple(protected)
        link_set = LinkSet(human, links)
        protected = tuple(
            link_set.protected(o, f"obstacles.{i} ('{o.name}').links")
            for i, o in enumerate(self.obstacles)
        )
        return link_set, protected

    # The servo loop ----------------------------------------------------------------------

    def run(self) -> Trajectory:
        s = self.settings
        dt = s.dt
        nq = self.human.nq
        steps = int(math.ceil(s.duration / dt))
        q = self.q.copy()
        qd = np.zeros(nq)
        rec: dict[str, list[Any]] = {k: [] for k in ("t", "q", "qd", "tau", "x", "speed", "clear")}
        # (t, distance to the target, the free servo's cumulative approach) of the current leg.
        window: deque[tuple[float, float, float]] = deque()
        approach = 0.0
        status, message = "timeout", f"the goal was not reached within {s.duration:g} s"
        t = 0.0
        try:
            for k in range(steps + 1):
                t = k * dt
                tau, x, xd, clear = self._servo(q, qd, t)
                speed = float(np.linalg.norm(xd))
                if not (
                    np.all(np.isfinite(tau))
                    and np.all(np.isfinite(q))
                    and speed < 100.0 * s.v_max
                    and np.all(np.abs(qd) < 100.0)
                ):
                    status = "diverged"
                    message = (
                        f"the simulation diverged at t = {t:.3f} s (end-effector speed "
                        f"{speed:.3g} m/s); lower eta or k_v, or raise the rate"
                    )
                    break
                error = float(np.linalg.norm(self.target - x))
                if k % s.record_every == 0 or self._contact is not None:
                    self._record(rec, t, q, qd, tau, x, speed, clear)
                if self._contact is not None:
                    status = "collision"
                    message = self._collision_message(self._contact, t)
                    break
                if self.leg < len(self.targets) - 1:
                    if error <= s.via_tolerance:
                        # On to the next target; the stall window restarts with the leg.
                        self.leg += 1
                        self.target = self.targets[self.leg]
                        window.clear()
                        approach = 0.0
                        error = float(np.linalg.norm(self.target - x))
                elif error <= s.goal_tolerance and speed <= s.settle_speed:
                    status = "reached"
                    message = f"reached the goal within {error * 1e3:.2f} mm at t = {t:.3f} s"
                    break
                # window[0]: the latest sample at least stall_time old, once there is one.
                window.append((t, error, approach))
                approach += dt * min(s.v_max, s.k_p / s.k_v * error)
                while len(window) > 1 and t - window[1][0] >= s.stall_time - 0.5 * dt:
                    window.popleft()
                old_t, old_error, old_approach = window[0]
                if t - old_t >= s.stall_time - 0.5 * dt:
                    progress = old_error - error
                    # Slow and still (the paper's stable positioning short of the goal),
                    # or moving without getting closer: the hand creeps along an obstacle
                    # or the self-motion wanders while the hand is held.
                    held = speed <= s.settle_speed and progress < s.stall_progress
                    creeping = progress < s.stall_ratio * (approach - old_approach)
                    if held or creeping:
                        status = "local_minimum"
                        message = self._stall_message(q, t, error)
                        break
                if k == steps:
                    break
                qdd = self._qdd
                qd[self.active] += dt * qdd
                q[self.active] += dt * qd[self.active]
            if rec["t"] and rec["t"][-1] != t and status != "diverged":
                self._record(rec, t, q, qd, tau, x, speed, clear)
        except KeyboardInterrupt:
            status, message = "interrupted", f"interrupted at t = {t:.3f} s"
        return self._trajectory(rec, status, message)

    def _record(
        self,
        rec: dict[str, list[Any]],
        t: float,
        q: np.ndarray,
        qd: np.ndarray,
        tau: np.ndarray,
        x: np.ndarray,
        speed: float,
        clear: list[float],
    ) -> None:
        rec["t"].append(t)
        rec["q"].append(q.copy())
        rec["qd"].append(qd.copy())
        rec["tau"].append(tau.copy())
        rec["x"].append(x.copy())
        rec["speed"].append(speed)
        rec["clear"].append(list(clear))

    def _step_torques(
        self, q: np.ndarray, qd: np.ndarray, t: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[float]]:
        """Gamma of eq. 30 at (q, qdot, t), the end effector's position and velocity."""
        s, model, data, a, dt = self.settings, self.model, self.data, self.active, self.settings.dt
        kin = self.human.kinematics(q)
        jac = kin.jacobian(self.frame_id)[:3, a]
        x = kin.position(self.frame_id).copy()
        xd = jac @ qd[a]
        # The servo period's kinematics: the step ends at q+ = q + dt qdot+ (semi-implicit
        # Euler), where the end effector's velocity is J(q+) qdot+. Decoupling it over the
        # period, J(q+) qdot+ = xdot + dt F*, takes J+ = J(q+) and the period's mean
        # Jdot qdot, (J+ - J) qdot / dt, in eq. 31 (their dt -> 0 limits: J, Jdot qdot).
        # q+ is predicted with the last step's acceleration (an O(dt^2) change of q).
        q_next = q.copy()
        q_next[a] += dt * qd[a] + dt * dt * self._qdd
        jac_next = pin.computeFrameJacobian(
            model, data, q_next, self.frame_id, pin.LOCAL_WORLD_ALIGNED
        )[:3, a]
        drift = (jac_next - jac) @ qd[a] / dt  # (3,) [m/s^2]
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        self._mass = mass[np.ix_(a, a)]
        self._factor = cho_factor(self._mass)
        nle = pin.nonLinearEffects(model, data, q, qd)[a]
        self._nle = nle
        ainv_jt = cho_solve(self._factor, jac_next.T)  # A^-1 J^T, (n, 3)
        lam, lam_pinv = kinetic_energy_matrix(jac_next @ ainv_jt, s.max_condition)
        # N^T = I - J^T Jbar^T (dynamically consistent: J A^-1 N^T = 0), from the exact
        # pseudo-inverse, which stays a projector where J loses rank.
        null_t = np.eye(a.size) - jac_next.T @ (ainv_jt @ lam_pinv).T
        tau_obst, clear, contact = self._obstacle_torques(kin, qd, t, null_t)
        tau_limits = self._limit_torques(kin, qd, null_t, ainv_jt, lam_pinv, jac_next)
        self._jac, self._tau_limits = jac_next, tau_limits
        # Eqs. 13-15: the velocity-limited straight-line servo.
        xdot_d = (s.k_p / s.k_v) * (self.target - x)
        norm = float(np.linalg.norm(xdot_d))
        nu = 1.0 if norm <= s.v_max else s.v_max / norm
        desired = nu * xdot_d  # (3,) [m/s]
        if s.goal_fade and self.leg == len(self.targets) - 1 and np.any(tau_obst):
            # Near the goal the obstacles' push on the end effector fades, by Ge and Cui's
            # (2000) factor (|x_d - x| / goal_fade)^2, so that a goal inside a region of
            # influence is still the field's minimum; their null-space share, which moves
            # the links and not the hand, acts in full.
            fade = min(1.0, float(np.linalg.norm(self.goal - x)) / s.goal_fade) ** 2
            tau_obst = null_t @ tau_obst + fade * (tau_obst - null_t @ tau_obst)
        if s.obstacle_speed == "limited" and np.any(tau_obst):
            # The end effector's share of eq. 25: the acceleration J A^-1 Gamma_obstacles
            # it gives the hand (the decoupled unit mass of eq. 6). Eq. 30 adds it to
            # F*_m; written as k_v times a velocity it joins the desired velocity of
            # eq. 14, and eq. 15's limit applies to the sum. The rest, N^T Gamma_obstacles,
            # moves the links without moving the hand and acts as it is.
            push = jac_next @ cho_solve(self._factor, tau_obst)  # (3,) [m/s^2]
            tau_obst = null_t @ tau_obst
            desired = desired + push / s.k_v
            norm = float(np.linalg.norm(desired))
            if norm > s.v_max:
                desired *= s.v_max / norm
        force = -s.k_v * (xd - desired)
        # Eq. 31: Lambda (F* - Jdot qdot) + mu + p in joint space, b + g = nonLinearEffects.
        tau_motion = jac_next.T @ (lam @ (force - drift)) + nle
        rest = s.rest_stiffness * (q[a] - self.q[a]) if s.rest_stiffness else 0.0
        tau_motion += null_t @ (self._mass @ (-s.null_damping * qd[a] - rest))
        self._contact = contact
        return tau_motion + tau_obst + tau_limits, x, xd, clear

    def _limit_torques(
        self,
        kin: Kinematics,
        qd: np.ndarray,
        null_t: np.ndarray,
        ainv_jt: np.ndarray,
        lam_pinv: np.ndarray,
        jac: np.ndarray,
    ) -> np.ndarray:
        """Gamma_joint-limit (eqs. 27-29) for the barrier's gamma as joint accelerations, (n,).

        The self-motion's share: null-space torques N^T A z, whose joint accelerations
        N z match gamma on the barrier joints in the damped least-squares sense (damping
        ``_NULL_DAMPING``: a joint whose row of N is much shorter, one the self-motion
        hardly moves, is mostly left out rather than bought with a violent self-motion);
        the rest, gamma - N z on those joints, as each joint's own force (eq. 30).
        """
        s, a = self.settings, self.active
        gamma = self.barrier.joint_forces(kin)[a]
        if not np.any(gamma):
            return np.zeros(a.size)
        if s.barrier_damping:
            gamma = gamma + self._limit_damping(kin.q[a], qd[a])
        # Eq. 30's joint-limit torque acts on its own joint (a diagonal Gamma), scaled by the
        # joint's effective inertia 1 / (A^-1)_ii so that gamma is the acceleration it
        # gives the joint, whatever the model's masses.
        inertia = 1.0 / np.diag(cho_solve(self._factor, np.eye(a.size)))
        if s.joint_limits == "direct":
            return inertia * gamma
        rows = np.flatnonzero(gamma)
        # Joint accelerations that null-space torques N^T A z give: N z, N = I - Jbar J.
        null = np.eye(a.size) - ainv_jt @ lam_pinv @ jac
        sub = null[rows]  # (k, n)
        gram = sub @ sub.T + _NULL_DAMPING**2 * np.eye(rows.size)
        z = sub.T @ np.linalg.solve(gram, gamma[rows])
        remainder = np.zeros(a.size)
        remainder[rows] = gamma[rows] - sub @ z
        return null_t @ (self._mass @ z) + inertia * remainder

    def _limit_damping(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Damping of the joints closing in on a limit inside its barrier, (n,) [rad/s^2]."""
        s, a = self.settings, self.active
        lo, hi = self.human.lower[a], self.human.upper[a]
        rho_min = self.barrier.rho_min
        out = np.zeros(a.size)
        for i in range(a.size):
            for rho, closing, sign in (
                (q[i] - lo[i], min(qd[i], 0.0), 1.0),
                (hi[i] - q[i], max(qd[i], 0.0), -1.0),
            ):
                if rho < s.joint_rho_0 and closing:
                    stiffness = _firas_stiffness(rho, s.joint_rho_0, s.joint_eta, rho_min)
                    out[i] += sign * 2.0 * s.barrier_damping * math.sqrt(stiffness) * abs(closing)
        return out

    def _obstacle_torques(
        self, kin: Kinematics, qd: np.ndarray, t: float, null_t: np.ndarray
    ) -> tuple[np.ndarray, list[float], _Contact | None]:
        """Eqs. 18, 20, 23-25: FIRAS torques on the protected links, and their clearances.

        Returns:
            Gamma_obstacles (n,), the clearance to each obstacle [m], and the deepest
            contact of a protected link with an obstacle (``None`` when all are clear).
        """
        s, a = self.settings, self.active
        tau = np.zeros(a.size)
        clear = []
        contact: _Contact | None = None
        self._per_obstacle = []
        for index, (obstacle, protected, rho_min) in enumerate(
            zip(self.obstacles, self.protected, self.rho_min, strict=True)
        ):
            nearest = math.inf
            own = np.zeros(a.size)
            closest: tuple[str, float] | None = None  # the PSP deepest in the region
            for found in self.links.distances(kin, obstacle, t, None, protected):
                nearest = min(nearest, found.distance)
                if found.distance <= 0.0 and (contact is None or found.distance < contact.depth):
                    contact = _Contact(index, found.link, found.found.point.copy(), found.distance)
                rho = found.distance - obstacle.margin
                if rho >= obstacle.rho_0:
                    continue
                if closest is None or rho < closest[1]:
                    closest = (found.link, rho)
                slope = firas(rho, obstacle.rho_0, s.eta, rho_min)[1]
                capsule = self.links.capsule(kin, self.links.index(found.link))
                jn = found.found.normal @ capsule.point_jacobian(found.found.lam)[:, a]
                if s.barrier_damping:
                    # The PSP closing in on the obstacle, damped at the ratio zeta of the
                    # barrier's local stiffness U'' (a spring the PSP would ring on).
                    closing = min(float(jn @ qd[a]), 0.0)  # [m/s], < 0 toward it
                    stiffness = _firas_stiffness(rho, obstacle.rho_0, s.eta, rho_min)
                    slope += 2.0 * s.barrier_damping * math.sqrt(stiffness) * closing
                slope = max(slope, -s.max_acceleration)
                inv_mass = float(jn @ cho_solve(self._factor, jn))
                if s.avoidance == "null_space":
                    # Only the self-motion that leaves the hand alone; a PSP that the
                    # self-motion hardly moves along n (< 10 % of its full mobility)
                    # would need a violent self-motion, which leaks into the hand.
                    full = inv_mass
                    jn = null_t @ jn
                    inv_mass = float(jn @ cho_solve(self._factor, jn))
                    if inv_mass < 0.1 * full:
                        continue
                if inv_mass < 1e-9:
                    continue  # the moving joints cannot move this point along n
                # Effective mass of the PSP along n: F* is the PSP's acceleration (eq. 20).
                own += jn * (-slope / inv_mass)
            tau += own
            self._per_obstacle.append((own, closest))
            clear.append(nearest)
        return tau, clear, contact

    def _stall_message(self, q: np.ndarray, t: float, error: float) -> str:
        """Why the arm stalled, from the forces of the last step (at q, t)."""
        a = self.active
        last = self.leg == len(self.targets) - 1
        where = (
            "the goal"
            if last
            else f"intermediate goal {self.leg + 1} ({', '.join(f'{v:g}' for v in self.target)})"
        )
        head = (
            f"stalled {error * 1e3:.1f} mm from {where} at t = {t:.3f} s: a local minimum of "
            "the potential field (Khatib 1986 section 8)"
        )
        # The hand's acceleration from each term of eq. 30, along the way to the target.
        x = self.human.kinematics(q).position(self.frame_id)
        way = (self.target - x) / max(error, 1e-12)

        def against(tau: np.ndarray) -> float:
            return -float(way @ (self._jac @ cho_solve(self._factor, tau)))

        causes = []
        for obstacle, (tau, closest) in zip(self.obstacles, self._per_obstacle, strict=True):
            if closest is None or against(tau) <= 0.0:
                continue
            link, rho = closest
            inside = (
                f"link '{link}' {rho * 1e3:.0f} mm from its margin, within rho_0 = "
                f"{obstacle.rho_0 * 1e3:.0f} mm"
            )
            causes.append((against(tau), f"obstacle '{obstacle.name}' ({inside})"))
        if against(self._tau_limits) > 0.0:
            kin = self.human.kinematics(q)
            gamma = self.barrier.joint_forces(kin)[a]
            names = [self.human.joint_names[i] for i in a[np.flatnonzero(gamma)]]
            causes.append((against(self._tau_limits), f"the limits of {', '.join(names)}"))
        causes.sort(reverse=True)
        strong = [text for push, text in causes if push >= 0.1 * causes[0][0]] if causes else []
        if strong:
            held = f"; the hand is held back by {' and '.join(strong)}"
        else:
            held = "; the arm cannot move the hand further that way (out of reach or singular)"
        advice = (
            ". The motion does not plan around obstacles: give intermediate goals ([motion] "
            "via) that lead around them; if the goal itself lies within rho_0 of an obstacle "
            "for a protected link, let the obstacles' push on the hand fade near the goal "
            "([motion] goal_fade)"
            if any(text.startswith("obstacle") for text in strong)
            else ""
        )
        return head + held + advice

    def _collision_message(self, contact: _Contact, t: float) -> str:
        """Why a protected link touched an obstacle, with what to change."""
        s = self.settings
        obstacle = self.obstacles[contact.obstacle]
        where = (
            f"link '{contact.link}' touched obstacle '{obstacle.name}' "
            f"({contact.depth * 1e3:.1f} mm) at t = {t:.3f} s"
        )
        # The obstacle's own speed toward the link's closest point over the last step.
        dt = min(s.dt, t) if t > 0.0 else 0.0
        closing = 0.0
        if dt > 0.0 and obstacle.moving:
            before = obstacle.point_distance(contact.point, t - dt).distance
            closing = (before - obstacle.point_distance(contact.point, t).distance) / dt
        if closing > s.v_max:
            escape = (
                "the arm may not outrun it, its end effector held to V_max (obstacle_speed "
                "= 'limited'): raise v_max or rho_0, or set obstacle_speed = 'free'"
                if s.obstacle_speed == "limited"
                else "the FIRAS forces could not keep the link ahead of it: raise eta or rho_0"
            )
            return (
                f"{where}: the obstacle closed in at {closing:.3g} m/s, faster than "
                f"V_max = {s.v_max:g} m/s; {escape}"
            )
        return f"{where}: the FIRAS forces did not keep it clear; raise eta or rho_0"

    def _servo(
        self, q: np.ndarray, qd: np.ndarray, t: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[float]]:
        """One servo step: Gamma of eq. 30 and the joint accelerations (``self._qdd``).

        Eq. 31 is decoupled over the step at q+ = q + dt qdot + dt^2 qddot, predicted with
        the last step's accelerations. Where the accelerations change fast (a stiff FIRAS
        force, a violent self-motion), the prediction misses q+ and the end effector's
        velocity at q+ misses the servo's; the torques are then recomputed at the q+ of the
        new accelerations (a fixed point: the change of q+ is dt^2 times that of qddot).
        """
        a, dt = self.active, self.settings.dt
        for _ in range(_PREDICTIONS):
            predicted = self._qdd
            out = self._step_torques(q, qd, t)
            self._qdd = cho_solve(self._factor, out[0] - self._nle)  # A qdd = Gamma - b - g
            # What missing q+ by dt^2 (qdd - predicted) does to the hand's velocity at q+,
            # |dJ qdot+| <= |dq| |qdot+| times a lever arm of about a metre.
            miss = dt * dt * float(np.max(np.abs(self._qdd - predicted)))
            if miss * float(np.sum(np.abs(qd[a] + dt * self._qdd))) <= _PREDICTION_TOLERANCE:
                break
        return out

    def _trajectory(self, rec: dict[str, list[Any]], status: str, message: str) -> Trajectory:
        human = self.human
        k = len(rec["t"])
        n_obst = len(self.obstacles)
        specs = []
        for obstacle in self.obstacles:
            try:
                specs.append(obstacle.to_spec())
            except PostureError:
                specs.append({"name": obstacle.name, "note": "pose given as a function"})
        return Trajectory(
            human=human.name,
            frame=self.frame,
            goal=self.goal.copy(),
            joint_names=human.joint_names,
            active_joints=tuple(human.joint_names[i] for i in self.active),
            times=np.array(rec["t"], dtype=float),
            q=np.array(rec["q"], dtype=float).reshape(k, human.nq),
            velocity=np.array(rec["qd"], dtype=float).reshape(k, human.nq),
            torques=np.array(rec["tau"], dtype=float).reshape(k, self.active.size),
            end_effector=np.array(rec["x"], dtype=float).reshape(k, 3),
            speed=np.array(rec["speed"], dtype=float),
            obstacle_names=tuple(o.name for o in self.obstacles),
            clearance=np.array(rec["clear"], dtype=float).reshape(k, n_obst),
            status=status,
            message=message,
            settings=self.settings,
            obstacles=tuple(specs),
            limits=np.vstack([human.lower, human.upper]),
        )
