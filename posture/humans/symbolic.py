r"""Symbolic kinematics of a Pinocchio model in CasADi, for the CasADi forms of terms.

The PyPI ``pin`` wheel has no ``pinocchio.casadi``, so this module writes a loaded
:class:`pinocchio.Model` (revolute and prismatic joints on any axis, free-flyer; placements,
frames, masses, centres of mass) as CasADi ``SX``: frame placements, centre of mass,
potential energy, gravity and static torques, and frame Jacobians by automatic
differentiation, for the IPOPT formulations of :mod:`posture.solvers.ipopt` (Mi et al.
2004); they agree with Pinocchio to 1e-10.

Forward kinematics follows Pinocchio exactly,

.. math::

    {}^0M_i(q) = {}^0M_{\lambda(i)}(q)\; {}^{\lambda(i)}M_i^{\text{placement}}\; M_i(q_i),
    \qquad {}^0M_f = {}^0M_{\text{parent}(f)}\; {}^{\text{parent}(f)}M_f,

with lambda(i) the parent joint. Jacobians are derivatives with respect to the tangent
vector v (nv entries): for one-degree-of-freedom joints v_i is q_i itself; for a free-flyer
the configuration is perturbed on the right, M(q (+) v) = M(q) (I + [v]), whose derivative
at v = 0 is Pinocchio's local-frame velocity convention. Frame Jacobians are returned in
Pinocchio's ``LOCAL_WORLD_ALIGNED`` convention: rows 0-2 d(position)/dv, rows 3-5 the
world angular velocity omega with dR/dv_k = [omega_k]_x R (Zhao and Badler eqs. 5-6).

CasADi is an optional dependency (``pip install 'posture[ipopt]'``); it is imported when a
function of this module first needs it, and :class:`~posture.exceptions.SolverNotAvailable`
names the extra when it is missing.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from posture.exceptions import FrameNotFound, HumanModelError, SolverError, SolverNotAvailable
from posture.humans.joints import AXES, ONE_DOF_JOINTS

if TYPE_CHECKING:  # pragma: no cover
    import casadi

__all__ = [
    "SUPPORTED_JOINTS",
    "SymbolicKinematics",
    "require_casadi",
]

#: Pinocchio joint models this module translates.
SUPPORTED_JOINTS = (*ONE_DOF_JOINTS, "JointModelFreeFlyer")


# CasADi's code generators write into the working directory, which is one per process:
# threads that generate code take turns (a build step, not a solve).


def require_casadi() -> Any:
    """The ``casadi`` module, imported on first use.

    Raises:
        SolverNotAvailable: If CasADi is not installed, naming the extra to install.
    """
    try:
        import casadi
    except ImportError as exc:  # pragma: no cover - casadi is installed in the dev venv
        raise SolverNotAvailable(
            "method 'ipopt' needs CasADi (with its IPOPT plugin), which is not installed; "
            "install it with: pip install 'posture[ipopt]'"
        ) from exc
    return casadi


def _skew(ca: Any, v: Any) -> Any:
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]),
        ca.horzcat(v[2], 0, -v[0]),
        ca.horzcat(-v[1], v[0], 0),
    )


def _axis_rotation(ca: Any, axis: np.ndarray, angle: Any) -> Any:
    """Rodrigues' rotation about a unit axis, (3, 3) SX; exact for the principal axes."""
    c, s = ca.cos(angle), ca.sin(angle)
    x, y, z = (float(a) for a in axis)
    if (x, y, z) == (1.0, 0.0, 0.0):
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if (x, y, z) == (0.0, 1.0, 0.0):
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    if (x, y, z) == (0.0, 0.0, 1.0):
        return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return ca.DM.eye(3) + s * ca.DM(k) + (1 - c) * ca.DM(k @ k)


def _quaternion_matrix(ca: Any, quat: Any) -> Any:
    """Rotation of a unit quaternion [x, y, z, w] (Pinocchio's order), (3, 3) SX."""
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


class SymbolicKinematics:
    """Forward kinematics, Jacobians, COM, energy and torques of a model as CasADi SX.

    Expressions are built on first request and cached, so the goals and cost terms of a
    task share one expression graph. Frames are named as :class:`posture.humans.Human`
    names them (the last frame of a given name wins, like ``Human.frame_id``) or given by
    index.

    Attributes:
        model: The Pinocchio model (read, never modified).
        q: Configuration symbol, (nq, 1) SX. A caller that gives its own must give a purely
            symbolic vector (``SX.sym``), since Jacobians differentiate with respect to it.
        v: Tangent symbol, (nv, 1) SX: the entries of ``q`` for one-DOF joints, extra
            symbols ``dv_<joint>`` (evaluated at 0) for free-flyer joints.
        nq: Configuration size.
        nv: Tangent size.
    """

    def __init__(self, model: pin.Model, q: casadi.SX | None = None):
        ca = require_casadi()
        self._ca = ca
        self.model = model
        self.nq, self.nv = int(model.nq), int(model.nv)
        if q is None:
            q = ca.SX.sym("q", self.nq)
        if q.shape != (self.nq, 1) or not q.is_symbolic():
            raise SolverError(
                f"q: expected a symbolic (SX.sym) column of {self.nq} entries, got shape {q.shape}"
            )
        self.q = q
        v_parts: list[Any] = [None] * model.njoints
        deltas = []
        self._kinds: list[tuple[str, Any]] = [("universe", None)]
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            name = joint.shortname()
            if name not in SUPPORTED_JOINTS:
                raise HumanModelError(
                    f"joint '{model.names[jid]}' is a {name}, which posture cannot write in "
                    f"CasADi; supported joints: {', '.join(SUPPORTED_JOINTS)}"
                )
            iq, iv = joint.idx_q, joint.idx_v
            if name == "JointModelFreeFlyer":
                delta = ca.SX.sym(f"dv_{model.names[jid]}", 6)
                deltas.append(delta)
                v_parts[jid] = (iv, delta)
                self._kinds.append(("free", (iq, delta)))
            else:
                v_parts[jid] = (iv, q[iq])
                if "Unaligned" in name:
                    axis = np.array(joint.extract().axis, dtype=float).reshape(3)
                else:
                    axis = np.array(AXES[name[-1]])
                kind = "prismatic" if "JointModelP" in name else "revolute"
                self._kinds.append((kind, (iq, axis)))
        ordered = sorted((p for p in v_parts if p is not None), key=lambda t: t[0])
        self.v = ca.vertcat(*(p[1] for p in ordered)) if ordered else ca.SX(0, 1)
        self._delta = ca.vertcat(*deltas) if deltas else None
        self._frame_ids = {f.name: i for i, f in enumerate(model.frames)}
        self._joints: dict[int, tuple[Any, Any]] = {0: (ca.SX.eye(3), ca.SX.zeros(3, 1))}
        self._frames: dict[int, tuple[Any, Any]] = {}
        self._jacobians: dict[Any, Any] = {}
        self._energy: Any = None
        self._gravity: Any = None

    @classmethod
    def from_human(cls, human: Any, q: casadi.SX | None = None) -> SymbolicKinematics:
        """The symbolic kinematics of a :class:`posture.humans.Human`'s model."""
        return cls(human.model, q)

    # Helpers ------------------------------------------------------------------------------

    def _at_zero(self, expr: Any) -> Any:
        """Evaluate the free-flyer tangent perturbations at 0 (a no-op without them)."""
        if self._delta is None:
            return expr
        return self._ca.substitute(expr, self._delta, self._ca.DM.zeros(self._delta.shape))

    def frame_id(self, frame: str | int) -> int:
        """Index of a frame given by name or index.

        Raises:
            FrameNotFound: With the valid names, for an unknown name or index.
        """
        if isinstance(frame, (int, np.integer)):
            if 0 <= int(frame) < self.model.nframes:
                return int(frame)
            raise FrameNotFound(str(frame), self._frame_ids)
        try:
            return self._frame_ids[frame]
        except (KeyError, TypeError):
            raise FrameNotFound(str(frame), self._frame_ids) from None

    def _joint_motion(self, jid: int) -> tuple[Any, Any]:
        ca = self._ca
        kind, spec = self._kinds[jid]
        if kind == "revolute":
            iq, axis = spec
            return _axis_rotation(ca, axis, self.q[iq]), ca.SX.zeros(3, 1)
        if kind == "prismatic":
            iq, axis = spec
            return ca.SX.eye(3), ca.DM(axis) * self.q[iq]
        iq, delta = spec
        rot = _quaternion_matrix(ca, self.q[iq + 3 : iq + 7])
        # Right perturbation M(q) (I + [delta]): exact first derivative at delta = 0.
        return (
            rot @ (ca.SX.eye(3) + _skew(ca, delta[3:])),
            self.q[iq : iq + 3] + rot @ delta[:3],
        )

    def _placement(self, jid: int) -> tuple[Any, Any]:
        """World placement of joint ``jid``, perturbation symbols kept, (3, 3) and (3, 1)."""
        cached = self._joints.get(jid)
        if cached is not None:
            return cached
        ca = self._ca
        rot_parent, pos_parent = self._placement(int(self.model.parents[jid]))
        placement = self.model.jointPlacements[jid]
        rot_fixed = ca.DM(np.array(placement.rotation))
        pos_fixed = ca.DM(np.array(placement.translation).reshape(3, 1))
        rot_motion, pos_motion = self._joint_motion(jid)
        rot_local = rot_parent @ rot_fixed
        result = (
            rot_local @ rot_motion,
            pos_parent + rot_parent @ pos_fixed + rot_local @ pos_motion,
        )
        self._joints[jid] = result
        return result

    def _frame_placement(self, fid: int) -> tuple[Any, Any]:
        cached = self._frames.get(fid)
        if cached is not None:
            return cached
        ca = self._ca
        frame = self.model.frames[fid]
        rot_joint, pos_joint = self._placement(int(frame.parentJoint))
        rot = rot_joint @ ca.DM(np.array(frame.placement.rotation))
        pos = pos_joint + rot_joint @ ca.DM(np.array(frame.placement.translation).reshape(3, 1))
        self._frames[fid] = (rot, pos)
        return rot, pos

    def _spatial_jacobian(self, rot: Any, pos: Any) -> Any:
        """[d pos / dv; omega] for a body-fixed point with orientation ``rot``, (6, nv)."""
        ca = self._ca
        linear = ca.jacobian(pos, self.v)
        d_rot = ca.jacobian(ca.vec(rot), self.v)  # row i + 3 j is d R[i, j] / dv
        # omega_k = vee(dR/dv_k R^T): omega_x = sum_j dR[2, j] R[1, j], and cyclically.
        rows = []
        for a, b in ((2, 1), (0, 2), (1, 0)):
            rows.append(sum(d_rot[a + 3 * j, :] * rot[b, j] for j in range(3)))
        return self._at_zero(ca.vertcat(linear, *rows))

    # Placements ----------------------------------------------------------------------------

    def joint_placement(self, joint: int) -> tuple[casadi.SX, casadi.SX]:
        """World rotation (3, 3) and origin (3, 1) [m] of joint ``joint`` (``oMi``)."""
        rot, pos = self._placement(int(joint))
        return self._at_zero(rot), self._at_zero(pos)

    def frame_placement(self, frame: str | int) -> tuple[casadi.SX, casadi.SX]:
        """World rotation (3, 3) (columns = frame axes) and origin (3, 1) [m] (``oMf``)."""
        rot, pos = self._frame_placement(self.frame_id(frame))
        return self._at_zero(rot), self._at_zero(pos)

    def position(self, frame: str | int) -> casadi.SX:
        """World position of a frame origin, (3, 1) [m]."""
        return self.frame_placement(frame)[1]

    def rotation(self, frame: str | int) -> casadi.SX:
        """World orientation of a frame (columns are its axes), (3, 3)."""
        return self.frame_placement(frame)[0]

    def point_position(self, joint: int, point: Any) -> casadi.SX:
        """World position of a point fixed in joint ``joint``'s frame, (3, 1) [m].

        Args:
            joint: Joint index.
            point: Coordinates in the joint frame, (3,) [m] (numbers or SX).
        """
        rot, pos = self._placement(int(joint))
        return self._at_zero(pos + rot @ self._ca.reshape(point, 3, 1))

    # Jacobians -----------------------------------------------------------------------------

    def jacobian(self, frame: str | int) -> casadi.SX:
        """Frame Jacobian [linear; angular] at the frame origin, world axes, (6, nv).

        Pinocchio's ``getFrameJacobian(..., LOCAL_WORLD_ALIGNED)``, by automatic
        differentiation of the frame placement.
        """
        fid = self.frame_id(frame)
        key = ("frame", fid)
        if key not in self._jacobians:
            self._jacobians[key] = self._spatial_jacobian(*self._frame_placement(fid))
        return self._jacobians[key]

    def joint_jacobian(self, joint: int) -> casadi.SX:
        """Joint Jacobian [linear; angular] at the joint origin, world axes, (6, nv)."""
        key = ("joint", int(joint))
        if key not in self._jacobians:
            self._jacobians[key] = self._spatial_jacobian(*self._placement(int(joint)))
        return self._jacobians[key]

    def point_jacobian(self, joint: int, point: Any) -> casadi.SX:
        """Jacobian [linear; angular] of a point fixed in a joint frame, world axes, (6, nv).

        Args:
            joint: Joint index.
            point: Coordinates in the joint frame, (3,) [m].
        """
        rot, pos = self._placement(int(joint))
        return self._spatial_jacobian(rot, pos + rot @ self._ca.reshape(point, 3, 1))

    # Mass properties -----------------------------------------------------------------------

    def _body_coms(self) -> list[tuple[float, Any]]:
        """(mass [kg], world COM with perturbations) of every moving body with mass."""
        out = []
        for jid in range(1, self.model.njoints):
            inertia = self.model.inertias[jid]
            if inertia.mass == 0.0:
                continue
            rot, pos = self._placement(jid)
            lever = self._ca.DM(np.array(inertia.lever).reshape(3, 1))
            out.append((float(inertia.mass), pos + rot @ lever))
        return out

    def total_mass(self) -> float:
        """Mass of the moving bodies (``pin.computeTotalMass``: the universe is left out) [kg]."""
        return float(sum(self.model.inertias[j].mass for j in range(1, self.model.njoints)))

    def center_of_mass(self) -> casadi.SX:
        """Centre of mass of the moving bodies, world frame, (3, 1) [m] (``pin.centerOfMass``).

        Raises:
            HumanModelError: If the moving bodies have no mass.
        """
        bodies = self._body_coms()
        mass = sum(m for m, _ in bodies)
        if mass <= 0.0:
            raise HumanModelError("the model's moving bodies have no mass: no centre of mass")
        return self._at_zero(sum(m * c for m, c in bodies) / mass)

    def _energy_raw(self) -> Any:
        if self._energy is None:
            gravity = self._ca.DM(np.array(self.model.gravity.linear).reshape(1, 3))
            terms = [-m * (gravity @ c) for m, c in self._body_coms()]
            self._energy = sum(terms) if terms else self._ca.SX(0)
        return self._energy

    def potential_energy(self) -> casadi.SX:
        """Gravitational energy -sum_i m_i g^T c_i(q) of the moving bodies [J].

        Mi et al. 2004 eq. 3 summed over the model (``pin.computePotentialEnergy``).
        """
        return self._at_zero(self._energy_raw())

    def gravity(self) -> casadi.SX:
        """Generalized gravity g(q) = dV/dv, (nv, 1) [N m or N]."""
        if self._gravity is None:
            self._gravity = self._at_zero(self._ca.gradient(self._energy_raw(), self.v))
        return self._gravity

    def static_torque(self, loads: Sequence[tuple[int, Any, Any]] = ()) -> casadi.SX:
        r"""Static joint torques tau = g(q) - sum_k J_k^T F_k (Mi et al. eqs. 9-15), (nv, 1).

        Args:
            loads: Per load: the joint it acts on, the point of application in that joint's
                frame (3,) [m], and the wrench [f; m] it exerts on the body in world axes,
                moment about the point (6,) [N, N m]. Numbers or SX.

        Returns:
            ``pin.computeStaticTorque`` with the same loads [N m or N].
        """
        ca = self._ca
        tau = self.gravity()
        for joint, point, wrench in loads:
            jac = self.point_jacobian(joint, point)
            tau = tau - jac.T @ ca.reshape(wrench, 6, 1)
        return tau

    # Functions -----------------------------------------------------------------------------

    def function(self, name: str, outputs: Sequence[Any], **options: Any) -> casadi.Function:
        """A CasADi function of q evaluating the given expressions of this kinematics.

        Args:
            name: Function name.
            outputs: SX expressions built from this object.
            **options: CasADi function options (``jit``, ...).
        """
        return self._ca.Function(name, [self.q], list(outputs), options)
