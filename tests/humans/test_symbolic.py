"""Symbolic kinematics in CasADi against Pinocchio's numbers (posture.humans.symbolic)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from posture.exceptions import FrameNotFound, HumanModelError, SolverError, SolverNotAvailable
from posture.humans import example_robot_data_file, load_human
from tests.utils import one_dof_chain

ca = pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

from posture.humans.symbolic import SymbolicKinematics, require_casadi  # noqa: E402
from posture.solvers.ipopt.compilation import (  # noqa: E402
    compile_nlpsol,
    compiler_available,
    model_fingerprint,
)

TOL = 1e-10


def _ur5() -> pin.Model:
    return pin.buildModelFromUrdf(
        str(example_robot_data_file("ur_description/urdf/ur5_robot.urdf"))
    )


def _ur5_free_flyer() -> pin.Model:
    path = example_robot_data_file("ur_description/urdf/ur5_robot.urdf")
    return pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())


def _iowa15() -> pin.Model:
    return load_human("iowa15").model


MODELS = {
    "full_body": lambda: load_human("full_body").model,
    "female_p5": lambda: load_human("full_body", preset="female_p5").model,
    "iowa15": _iowa15,
    "ur5": _ur5,
    "ur5_free_flyer": _ur5_free_flyer,
    "all_one_dof_joints": one_dof_chain,
}


def _postures(model: pin.Model, count: int, seed: int) -> list[np.ndarray]:
    np.random.seed(seed)  # pin.randomConfiguration draws from NumPy's global generator
    # Unbounded joints (infinite or +-DBL_MAX limits) are drawn in [-1, 1].
    lo = np.where(np.abs(model.lowerPositionLimit) < 1e6, model.lowerPositionLimit, -1.0)
    hi = np.where(np.abs(model.upperPositionLimit) < 1e6, model.upperPositionLimit, 1.0)
    return [pin.randomConfiguration(model, lo, hi) for _ in range(count)]


@pytest.fixture(scope="module", params=sorted(MODELS))
def symbolic(request: pytest.FixtureRequest) -> tuple[pin.Model, ca.Function, list[int]]:
    model = MODELS[request.param]()
    kin = SymbolicKinematics(model)
    frames = list(range(model.nframes))
    # Jacobians of the last frame of every joint and of every operational frame.
    last = {}
    for i, frame in enumerate(model.frames):
        last[frame.parentJoint] = i
    jac_frames = sorted(
        {f for f in frames if model.frames[f].type == pin.OP_FRAME} | set(last.values())
    )
    outputs = [kin.position(f) for f in frames] + [kin.rotation(f) for f in frames]
    outputs += [kin.jacobian(f) for f in jac_frames]
    outputs += [kin.joint_jacobian(j) for j in range(1, model.njoints)]
    outputs += [kin.center_of_mass(), kin.potential_energy(), kin.gravity()]
    return model, kin.function("all", outputs), jac_frames


def test_frames_jacobians_com_energy_gravity_match_pinocchio(symbolic) -> None:
    model, fun, jac_frames = symbolic
    data = model.createData()
    n = model.nframes
    for q in _postures(model, 4, seed=1):
        out = [np.array(v, dtype=float) for v in fun(q)]
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for f in range(n):
            np.testing.assert_allclose(out[f].ravel(), data.oMf[f].translation, atol=TOL)
            np.testing.assert_allclose(out[n + f], data.oMf[f].rotation, atol=TOL)
        for k, f in enumerate(jac_frames):
            expected = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(out[2 * n + k], expected, atol=TOL)
        base = 2 * n + len(jac_frames)
        for j in range(1, model.njoints):
            expected = pin.getJointJacobian(model, data, j, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(out[base + j - 1], expected, atol=TOL)
        com, energy, gravity = out[base + model.njoints - 1 :]
        np.testing.assert_allclose(com.ravel(), pin.centerOfMass(model, data, q), atol=TOL)
        assert energy.item() == pytest.approx(
            pin.computePotentialEnergy(model, data, q), abs=TOL * max(1.0, abs(energy.item()))
        )
        expected = pin.computeGeneralizedGravity(model, data, q)
        # Torques reach hundreds of N m: 1e-10 relative to the largest.
        scale = max(1.0, float(np.abs(expected).max()))
        np.testing.assert_allclose(gravity.ravel(), expected, atol=TOL * scale)


@pytest.mark.parametrize("name", ["full_body", "ur5_free_flyer", "all_one_dof_joints"])
def test_static_torque_with_external_forces_matches_pinocchio(name: str) -> None:
    model = MODELS[name]()
    data = model.createData()
    rng = np.random.default_rng(3)
    joints = [1, model.njoints // 2, model.njoints - 1]
    points = [rng.normal(size=3) * 0.1 for _ in joints]
    wrenches = [rng.normal(size=6) * 10.0 for _ in joints]
    kin = SymbolicKinematics(model)
    fun = kin.function("tau", [kin.static_torque(list(zip(joints, points, wrenches, strict=True)))])
    for q in _postures(model, 3, seed=2):
        pin.forwardKinematics(model, data, q)
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        for j, point, wrench in zip(joints, points, wrenches, strict=True):
            rot = data.oMi[j].rotation
            f_local = rot.T @ wrench[:3]
            # The world moment is about the point; about the joint origin it gains r x f.
            m_local = rot.T @ wrench[3:] + np.cross(point, f_local)
            fext[j] = fext[j] + pin.Force(f_local, m_local)
        expected = pin.computeStaticTorque(model, data, q, pin.StdVec_Force(fext))
        scale = max(1.0, float(np.abs(expected).max()))
        np.testing.assert_allclose(np.array(fun(q)).ravel(), expected, atol=TOL * scale)


def test_frames_by_name_follow_the_human_and_unknown_names_fail() -> None:
    human = load_human("full_body")
    kin = SymbolicKinematics.from_human(human)
    assert kin.frame_id("right_grip") == human.frame_id("right_grip")
    with pytest.raises(FrameNotFound, match="right_gripp"):
        kin.position("right_gripp")
    with pytest.raises(FrameNotFound):
        kin.position(10_000)


def test_unsupported_joint_is_named() -> None:
    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(HumanModelError, match="ball.*JointModelSpherical"):
        SymbolicKinematics(model)


def test_q_must_be_symbolic() -> None:
    model = _ur5()
    x = ca.SX.sym("x", model.nq)
    with pytest.raises(SolverError, match="symbolic"):
        SymbolicKinematics(model, 2 * x)


def test_fingerprint_identifies_model_content() -> None:
    a, b = load_human("full_body"), load_human("full_body")
    scaled = load_human("full_body", preset="female_p5")
    assert a.model is not b.model
    assert model_fingerprint(a.model) == model_fingerprint(b.model)
    assert model_fingerprint(a.model) != model_fingerprint(scaled.model)


def test_missing_casadi_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "casadi", None)  # import casadi now raises ImportError
    with pytest.raises(SolverNotAvailable, match=r"pip install 'posture\[ipopt\]'"):
        require_casadi()
    with pytest.raises(SolverNotAvailable, match="posture"):
        SymbolicKinematics(_ur5())


@pytest.mark.skipif(compiler_available() is None, reason="no C compiler (gcc, cc, clang) found")
def test_compiled_nlp_matches_the_virtual_machine_and_is_cached(tmp_path: Path) -> None:
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p", 2)
    nlp = {"x": x, "p": p, "f": ca.sumsqr(x - p) + ca.sin(x[0]), "g": x[0] + x[1]}
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}
    args = {"x0": [0.0, 0.0], "p": [1.0, 2.0], "lbg": -np.inf, "ubg": 1.0}
    plain = ca.nlpsol("plain", "ipopt", nlp, opts)(**args)
    compiled = compile_nlpsol("tiny", nlp, opts, directory=tmp_path)(**args)
    np.testing.assert_allclose(np.array(compiled["x"]), np.array(plain["x"]), atol=1e-9)
    libraries = sorted(tmp_path.glob("tiny_*.so"))
    assert len(libraries) == 1
    stamp = libraries[0].stat().st_mtime_ns
    compile_nlpsol("tiny", nlp, opts, directory=tmp_path)
    assert libraries[0].stat().st_mtime_ns == stamp  # loaded, not rebuilt
