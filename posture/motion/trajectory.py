"""The result of a reach motion: time-stamped postures, torques and clearances.

A :class:`Trajectory` is what :func:`~posture.motion.simulate_reach` returns; it checks the
motion's invariants (goal reached, V_max of eq. 15 held, links clear, joints within their
limits), writes and reads the JSON format ``posture.motion/1`` that ``posture motion --out``
saves and the viewer plays back.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from posture.exceptions import InvalidInput
from posture.motion.settings import MotionSettings

#: How a run can end (``Trajectory.status``).
Status = Literal["reached", "local_minimum", "collision", "timeout", "diverged", "interrupted"]
STATUSES: tuple[str, ...] = get_args(Status)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A time-stamped reach motion (the output of :func:`~posture.motion.simulate_reach`).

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
