"""Tests of the DH-table builder (posture/humans/dh.py) and the iowa15 table."""

from __future__ import annotations

import copy
import math
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from posture.exceptions import HumanModelError, TaskFileError
from posture.humans.dh import (
    DHModel,
    DHTableError,
    build_dh_model,
    dh_transform,
    load_dh_file,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

IOWA15 = Path(__file__).resolve().parents[2] / "humans" / "iowa15.toml"


# ------------------------------------------------------------------ reference maths
# Written from the DH definition, independently of posture.humans.dh, so that a wrong
# convention in the builder cannot pass by agreeing with itself.


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    return out


def _rx(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    out = np.eye(4)
    out[1:3, 1:3] = [[c, -s], [s, c]]
    return out


def _tz(dist: float) -> np.ndarray:
    out = np.eye(4)
    out[2, 3] = dist
    return out


def _tx(dist: float) -> np.ndarray:
    out = np.eye(4)
    out[0, 3] = dist
    return out


def _base(xyz, rpy) -> np.ndarray:
    roll, pitch, yaw = rpy
    rx = _rx(roll)[:3, :3]
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    out = np.eye(4)
    out[:3, :3] = rz @ ry @ rx  # URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)
    out[:3, 3] = xyz
    return out


def direct_dh_chain(spec: dict, q: np.ndarray) -> list[np.ndarray]:
    """World pose of DH frames 1..n: base * prod_i T_{i-1,i}(q_i)."""
    base = spec.get("base", {})
    T = _base(base.get("xyz", (0, 0, 0)), base.get("rpy", (0, 0, 0)))
    poses = []
    for row, qi in zip(spec["joints"], q, strict=True):
        theta = row.get("theta", 0.0)
        d = row.get("d", 0.0)
        if row["type"] == "revolute":
            theta = theta + qi
        else:
            d = d + qi
        T = T @ _rz(theta) @ _tz(d) @ _tx(row.get("a", 0.0)) @ _rx(row.get("alpha", 0.0))
        poses.append(T.copy())
    return poses


def random_spec(rng: np.random.Generator, n: int) -> dict:
    joints = []
    for i in range(n):
        kind = "prismatic" if rng.random() < 0.3 else "revolute"
        joints.append(
            {
                "name": f"j{i}",
                "type": kind,
                "theta": float(rng.uniform(-math.pi, math.pi)),
                "d": float(rng.uniform(-0.3, 0.3)),
                "a": float(rng.uniform(-0.3, 0.3)),
                "alpha": float(rng.uniform(-math.pi, math.pi)),
                "lower": -2.0,
                "upper": 2.0,
                "mass": float(rng.uniform(0.1, 2.0)),
                "com": [float(v) for v in rng.uniform(-0.1, 0.1, 3)],
                "inertia": [0.01, 0.012, 0.015],
            }
        )
    return {
        "name": "random",
        "base": {
            "xyz": [float(v) for v in rng.uniform(-1, 1, 3)],
            "rpy": [float(v) for v in rng.uniform(-math.pi, math.pi, 3)],
        },
        "joints": joints,
        "frames": [
            {
                "name": "tool",
                "joint": f"j{n - 1}",
                "xyz": [0.05, -0.02, 0.1],
                "rpy": [0.3, -0.2, 0.1],
            },
            {"name": "mid", "joint": f"j{n // 2}", "xyz": [0.1, 0.0, 0.0]},
        ],
    }


def minimal_spec() -> dict:
    return {
        "name": "two",
        "joints": [
            {"name": "j0", "type": "revolute", "a": 0.3, "lower": -1.0, "upper": 1.0},
            {
                "name": "j1",
                "type": "prismatic",
                "alpha": 0.5,
                "lower": 0.0,
                "upper": 0.2,
            },
        ],
        "frames": [{"name": "tip", "joint": "j1", "xyz": [0.0, 0.0, 0.1]}],
    }


@pytest.fixture(scope="module")
def iowa() -> DHModel:
    return load_dh_file(IOWA15)


@pytest.fixture(scope="module")
def iowa_raw() -> dict:
    with open(IOWA15, "rb") as stream:
        return tomllib.load(stream)


# ------------------------------------------------------------------------- builder


def test_dh_transform_is_the_product_of_the_four_elementary_transforms():
    rng = np.random.default_rng(0)
    for theta, d, a, alpha in rng.uniform(-3, 3, (20, 4)):
        expected = _rz(theta) @ _tz(d) @ _tx(a) @ _rx(alpha)
        np.testing.assert_allclose(dh_transform(theta, d, a, alpha), expected, atol=1e-14)


@pytest.mark.parametrize("seed", range(4))
def test_link_frames_match_direct_product_of_dh_matrices(seed):
    rng = np.random.default_rng(seed)
    spec = random_spec(rng, n=int(rng.integers(3, 9)))
    dh = build_dh_model(spec)
    model, data = dh.model, dh.model.createData()
    assert model.nq == len(spec["joints"])
    assert dh.joint_names == tuple(j["name"] for j in spec["joints"])
    for _ in range(10):
        q = rng.uniform(-2.0, 2.0, model.nq)
        pin.framesForwardKinematics(model, data, q)
        for row, expected in zip(spec["joints"], direct_dh_chain(spec, q), strict=True):
            got = data.oMf[model.getFrameId(f"{row['name']}_link")].homogeneous
            np.testing.assert_allclose(got, expected, atol=1e-12)
        # An operational frame is its DH frame times its own xyz/rpy.
        tool = spec["frames"][0]
        expected = direct_dh_chain(spec, q)[-1] @ _base(tool["xyz"], tool["rpy"])
        np.testing.assert_allclose(
            data.oMf[model.getFrameId("tool")].homogeneous, expected, atol=1e-12
        )


def test_limits_inertias_and_frame_types_are_stored():
    rng = np.random.default_rng(7)
    spec = random_spec(rng, n=5)
    spec["joints"][2]["effort"] = 42.0
    dh = build_dh_model(spec)
    model = dh.model
    np.testing.assert_array_equal(model.lowerPositionLimit, [-2.0] * 5)
    np.testing.assert_array_equal(model.upperPositionLimit, [2.0] * 5)
    assert model.effortLimit[2] == 42.0
    assert np.isinf(model.effortLimit[0])
    for k, row in enumerate(spec["joints"], start=1):
        inertia = model.inertias[k]
        assert inertia.mass == pytest.approx(row["mass"])
        # The COM lies at F_i * com in the joint frame (F_i = DH frame i).
        f_i = dh_transform(row["theta"], row["d"], row["a"], row["alpha"])
        expected = f_i[:3, :3] @ np.array(row["com"]) + f_i[:3, 3]
        np.testing.assert_allclose(inertia.lever, expected, atol=1e-12)
        rot = f_i[:3, :3]
        np.testing.assert_allclose(
            inertia.inertia, rot @ np.diag(row["inertia"]) @ rot.T, atol=1e-12
        )
    types = {f.name: f.type for f in model.frames}
    assert types["j3_link"] == pin.FrameType.BODY
    assert types["tool"] == pin.FrameType.OP_FRAME
    assert types["j3"] == pin.FrameType.JOINT


def test_joint_types_are_revolute_z_and_prismatic_z():
    dh = build_dh_model(minimal_spec())
    assert dh.model.joints[1].shortname() == "JointModelRZ"
    assert dh.model.joints[2].shortname() == "JointModelPZ"


def _fd_frame_jacobian(model, data, q, frame_id, eps=1e-6):
    jac = np.zeros((6, model.nv))
    for k in range(model.nv):
        dq = np.zeros(model.nv)
        dq[k] = eps
        pin.framesForwardKinematics(model, data, q + dq)
        plus = data.oMf[frame_id].copy()
        pin.framesForwardKinematics(model, data, q - dq)
        minus = data.oMf[frame_id].copy()
        jac[:3, k] = (plus.translation - minus.translation) / (2 * eps)
        jac[3:, k] = pin.log3(plus.rotation @ minus.rotation.T) / (2 * eps)
    return jac


def _check_jacobians(dh: DHModel, frames, qs):
    model, data = dh.model, dh.model.createData()
    for q in qs:
        for name in frames:
            fid = model.getFrameId(name)
            jac = pin.computeFrameJacobian(
                model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            np.testing.assert_allclose(jac, _fd_frame_jacobian(model, data, q, fid), atol=2e-8)


def test_frame_jacobians_match_finite_differences_on_random_chain():
    rng = np.random.default_rng(11)
    dh = build_dh_model(random_spec(rng, n=7))
    qs = rng.uniform(-2.0, 2.0, (3, 7))
    _check_jacobians(dh, ["tool", "mid", "j6_link"], qs)


def test_frame_jacobians_match_finite_differences_on_iowa15(iowa):
    rng = np.random.default_rng(3)
    lo, hi = iowa.model.lowerPositionLimit, iowa.model.upperPositionLimit
    qs = [iowa.neutral.copy()] + list(rng.uniform(lo, hi, (2, iowa.nq)))
    _check_jacobians(iowa, ["right_fingertip", "right_hand", "right_elbow"], qs)


def test_metadata_defaults_and_weights():
    spec = minimal_spec()
    spec["joints"][0]["weight"] = [3.0, 5.0]
    spec["joints"][0]["segment"] = "upper_arm"
    spec["joints"][1]["neutral"] = 0.1
    spec["reference"] = {"stature": 1.6, "mass": 60.0, "sex": "female"}
    spec["paper_frame"] = {"scale": 0.01}
    dh = build_dh_model(spec)
    np.testing.assert_array_equal(dh.weights_below, [3.0, 1.0])
    np.testing.assert_array_equal(dh.weights_above, [5.0, 1.0])
    np.testing.assert_array_equal(dh.neutral, [0.0, 0.1])
    assert dh.segments == {"j0": "upper_arm"}
    assert dh.reference == {"stature": 1.6, "mass": 60.0, "sex": "female"}
    assert dh.extras == {"paper_frame": {"scale": 0.01}}
    assert dh.frame_names == ("tip",)
    with pytest.raises(ValueError):
        dh.neutral[0] = 1.0  # read-only: a shared model must not be edited in place


# ------------------------------------------------------------------- schema errors


def _set(spec: dict, path: str, value) -> dict:
    spec = copy.deepcopy(spec)
    *parents, last = path.split(".")
    node = spec
    for key in parents:
        node = node[int(key)] if isinstance(node, list) else node.setdefault(key, {})
    if value is _DELETE:
        del node[last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return spec


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "field", "words"),
    [
        ("joints.1.lower", _DELETE, "joints.1.lower", ["missing"]),
        ("name", _DELETE, "name", ["missing"]),
        ("joints.0.type", "spherical", "joints.0.type", ["revolute", "prismatic"]),
        ("joints.1.alpha", float("nan"), "joints.1.alpha", ["finite"]),
        ("joints.0.d", float("inf"), "joints.0.d", ["finite"]),
        ("joints.0.a", "0.3", "joints.0.a", ["number"]),
        ("joints.0.lower", 2.0, "joints.0.lower", ["above", "upper"]),
        ("frames.0.joint", "j9", "frames.0.joint", ["j0", "j1"]),
        ("joints.0.alfa", 0.1, "joints.0.alfa", ["alpha", "valid keys"]),
        ("joints.1.neutral", 0.5, "joints.1.neutral", ["outside"]),
        ("joints.1.name", "j0", "joints.1.name", ["already used"]),
        ("frames.0.name", "j0_link", "frames.0.name", ["already used"]),
        ("joints.0.weight", [1.0, 2.0, 3.0], "joints.0.weight", ["below, above"]),
        ("joints.0.weight", -1.0, "joints.0.weight.0", [">= 0"]),
        ("joints.0.com", [0.0, 0.0], "joints.0.com", ["3 numbers"]),
        ("joints.0.inertia", [1.0, 0.1, 0.1], "joints.0.inertia", ["triangle"]),
        ("joints.0.segment", "torso", "joints.0.segment", ["upper_arm", "forearm"]),
        ("joints.0.mass", -1.0, "joints.0.mass", [">= 0"]),
        ("convention", "modified", "convention", ["standard"]),
        ("base.xyz", [0.0, float("nan"), 0.0], "base.xyz.1", ["finite"]),
        ("reference", {"stature": 1.7, "mass": 70.0}, "reference.sex", ["missing"]),
        (
            "reference",
            {"stature": 1.7, "mass": 70.0, "sex": "m"},
            "reference.sex",
            ["female", "male"],
        ),
        ("joints", [], "joints", ["at least one"]),
        ("joints.0", "q1", "joints.0", ["table"]),
    ],
)
def test_schema_errors_name_the_field(path, value, field, words):
    spec = _set(minimal_spec(), path, value)
    with pytest.raises(DHTableError) as info:
        build_dh_model(spec, source="chain.toml")
    error = info.value
    assert error.field == field
    assert error.source == "chain.toml"
    message = str(error)
    assert message.startswith(f"chain.toml: {field}: ")
    for word in words:
        assert word in message


def test_schema_error_is_both_a_task_file_and_a_human_model_error():
    spec = _set(minimal_spec(), "joints.0.type", "ball")
    with pytest.raises(HumanModelError):
        build_dh_model(spec)
    with pytest.raises(TaskFileError):
        build_dh_model(spec)


def test_load_dh_file_names_the_file_and_the_field(tmp_path):
    bad_toml = tmp_path / "broken.toml"
    bad_toml.write_text('name = "x"\n[[joints]\n')
    with pytest.raises(DHTableError) as info:
        load_dh_file(bad_toml)
    assert info.value.source == str(bad_toml)
    assert "TOML" in str(info.value)

    bad_field = tmp_path / "field.toml"
    bad_field.write_text(
        'name = "x"\n[[joints]]\nname = "j0"\ntype = "revolute"\nlower = 1.0\nupper = -1.0\n'
    )
    with pytest.raises(DHTableError) as info:
        load_dh_file(bad_field)
    assert info.value.field == "joints.0.lower"
    assert str(bad_field) in str(info.value)

    with pytest.raises(HumanModelError) as info:
        load_dh_file(tmp_path / "missing.toml")
    assert "missing.toml" in str(info.value)


# -------------------------------------------------------------------------- iowa15


def test_iowa15_loads(iowa):
    assert iowa.name == "iowa15"
    assert iowa.nq == 15
    assert iowa.joint_names == tuple(f"q{i}" for i in range(1, 16))
    for name in (
        "right_shoulder",
        "right_elbow",
        "right_wrist",
        "right_hand",
        "right_grip",
        "right_fingertip",
        "torso",
    ):
        assert iowa.model.existFrame(name)
    assert set(iowa.segments) == set(iowa.joint_names)
    assert iowa.reference["sex"] == "male"


def test_iowa15_neutral_is_the_papers_and_inside_limits(iowa):
    expected = np.zeros(15)
    expected[9], expected[12] = math.pi / 2, -math.pi / 2
    np.testing.assert_allclose(iowa.neutral, expected, atol=1e-15)
    assert np.all(iowa.model.lowerPositionLimit <= iowa.neutral)
    assert np.all(iowa.neutral <= iowa.model.upperPositionLimit)


def test_iowa15_paper_postures_are_inside_limits(iowa):
    postures = np.array(iowa.extras["paper_frame"]["postures"])
    assert postures.shape == (10, 15)
    assert np.all(iowa.model.lowerPositionLimit <= postures)
    assert np.all(postures <= iowa.model.upperPositionLimit)
    # Model-unit postures are the printed ones with q7, q8 converted from cm to m.
    printed = np.array(iowa.extras["paper_frame"]["postures_paper"])
    scale = np.ones(15)
    scale[[6, 7]] = iowa.extras["paper_frame"]["scale"]
    np.testing.assert_allclose(postures, printed * scale, atol=1e-12)


def test_iowa15_neutral_is_standing_with_the_right_arm_down(iowa):
    model, data = iowa.model, iowa.model.createData()
    pin.framesForwardKinematics(model, data, iowa.neutral)

    def pos(name):
        return data.oMf[model.getFrameId(name)].translation

    shoulder, elbow, wrist = pos("right_shoulder"), pos("right_elbow"), pos("right_wrist")
    tip, torso = pos("right_fingertip"), pos("torso")
    # Torso upright above the origin (base of the spine); right shoulder on -y.
    np.testing.assert_allclose(torso[:2], 0.0, atol=1e-12)
    assert torso[2] > 0.3
    assert shoulder[1] < -0.1
    # Arm hangs straight down: elbow and wrist right below the shoulder.
    np.testing.assert_allclose(elbow[:2], shoulder[:2], atol=1e-12)
    np.testing.assert_allclose(wrist[:2], shoulder[:2], atol=1e-12)
    assert shoulder[2] > elbow[2] > wrist[2] > tip[2]
    # Thumb tip forward of the wrist (palm facing the thigh).
    assert tip[0] > wrist[0]


def test_iowa15_paper_postures_reach_the_paper_targets(iowa):
    paper = iowa.extras["paper_frame"]
    rot = np.array(paper["rotation"])
    trans = np.array(paper["translation"])
    targets = (rot @ (paper["scale"] * np.array(paper["targets"], dtype=float)).T).T
    targets += trans
    documented = np.array(paper["fit_residual_mm"])
    assert paper["fit_tolerance_mm"] <= 0.30

    model, data = iowa.model, iowa.model.createData()
    tip = model.getFrameId("right_fingertip")
    misses = []
    for q, target in zip(paper["postures"], targets, strict=True):
        pin.framesForwardKinematics(model, data, np.array(q))
        misses.append(np.linalg.norm(data.oMf[tip].translation - target) * 1e3)
    misses = np.array(misses)
    assert np.all(misses <= paper["fit_tolerance_mm"])
    # Per point, to the documented residual (rounded to 1 um in the file).
    np.testing.assert_allclose(misses, documented, atol=1e-3)


def test_iowa15_weights_reproduce_table1_discomfort(iowa):
    paper = iowa.extras["paper_frame"]
    for q, expected in zip(paper["postures"], paper["discomfort"], strict=True):
        dq = np.array(q) - iowa.neutral
        weights = np.where(dq < 0.0, iowa.weights_below, iowa.weights_above)
        assert np.sum(weights * dq**2) == pytest.approx(expected, rel=1e-3)


def test_iowa15_masses_follow_de_leva_fractions(iowa, iowa_raw):
    masses = {j["name"]: j.get("mass", 0.0) for j in iowa_raw["joints"]}
    body = iowa.reference["mass"]
    assert masses["q11"] == pytest.approx(0.0271 * body)  # upper arm
    assert masses["q13"] == pytest.approx(0.0162 * body)  # forearm
    assert masses["q15"] == pytest.approx(0.0061 * body)  # hand
    trunk = masses["q3"] + masses["q4"] + masses["q5"] + masses["q6"]
    assert trunk == pytest.approx((0.1596 + 0.1633 + 0.1117) * body)
    # Gravity pulls the arm COM below the shoulder at neutral.
    data = iowa.model.createData()
    com = pin.centerOfMass(iowa.model, data, iowa.neutral)
    assert com[2] > 0.0 and com[1] < 0.0
