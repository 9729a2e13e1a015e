"""Body angles measured from segment frames (posture.ergonomics.angles)."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest

from posture.ergonomics import (
    BodyAngles,
    body_angles,
    owas,
    reba,
    rula,
)
from posture.ergonomics.angles import twist_angle
from posture.exceptions import InvalidInput
from posture.humans import Human
from tests.conftest import random_postures
from tests.ergonomics import DEG, pose


def flat(angles: BodyAngles) -> dict[str, float]:
    out = {}
    for part, table in angles.to_dict().items():
        if isinstance(table, dict):
            out.update({f"{part}.{k}": v for k, v in table.items()})
    return out


def yawed_copy(human: Human, yaw: float, shift: tuple[float, float, float]) -> Human:
    """The same model placed elsewhere: the root joints and root frames moved by a yaw."""
    model = human.model.copy()
    place = pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, yaw), np.array(shift))
    for j in range(1, model.njoints):
        if model.parents[j] == 0:
            model.jointPlacements[j] = place * model.jointPlacements[j]
    for i in range(len(model.frames)):
        frame = model.frames[i]
        if frame.parentJoint == 0:
            frame.placement = place * frame.placement
            model.frames[i] = frame
    return Human(human.name, model, neutral=human.neutral)


# Neutral and single-joint checks -----------------------------------------------------------------


def test_neutral_full_body_has_mid_range_forearms(full_body: Human) -> None:
    a = body_angles(full_body, "neutral")
    assert a.right_arm is not None and a.left_arm is not None
    assert a.right_arm.wrist_twist == pytest.approx(0.0, abs=1e-12)
    assert a.left_arm.wrist_twist == pytest.approx(0.0, abs=1e-12)
    assert a.trunk.flexion == pytest.approx(0.0, abs=1e-12)


def test_zero_posture_of_full_body_is_the_anatomical_position(full_body: Human) -> None:
    a = body_angles(full_body, np.zeros(full_body.nq))
    values = flat(a)
    for key, value in values.items():
        if key.endswith(("wrist_twist", "hand_midline", "elbow_height", "knee_height")):
            continue
        assert value == pytest.approx(0.0, abs=1e-12), key
    # Palms forward at q = 0: the forearm is fully supinated, 90 deg from mid-range.
    assert a.right_arm is not None and a.left_arm is not None
    assert a.right_arm.wrist_twist == pytest.approx(-90 * DEG)
    assert a.left_arm.wrist_twist == pytest.approx(-90 * DEG)
    assert a.right_arm.elbow_height == pytest.approx(-0.276)
    assert a.right_arm.hand_midline == pytest.approx(0.21)
    assert a.assumed_neutral == ()


@pytest.mark.parametrize(
    ("joints", "key", "expected"),
    [
        ({"middle_lumbar_Z": 25}, "trunk.flexion", 25),
        ({"middle_lumbar_Z": 20, "middle_thoracic_Z": 15}, "trunk.flexion", 35),
        ({"middle_lumbar_Z": -15}, "trunk.flexion", -15),
        ({"middle_lumbar_X": 20}, "trunk.side_bend", -20),  # + lumbar_X bends right
        ({"middle_thoracic_Y": 30}, "trunk.twist", 30),
        ({"middle_cervical_Z": 25}, "neck.flexion", 25),
        ({"middle_cervical_Z": -15}, "neck.flexion", -15),
        ({"middle_cervical_X": 12}, "neck.side_bend", -12),
        ({"middle_cervical_Y": -40}, "neck.twist", -40),
        ({"right_shoulder_Z": 50}, "right_arm.upper_arm_flexion", 50),
        ({"right_shoulder_Z": -30}, "right_arm.upper_arm_flexion", -30),
        ({"right_shoulder_X": 40}, "right_arm.upper_arm_abduction", 40),
        ({"left_shoulder_X": 40}, "left_arm.upper_arm_abduction", 40),
        ({"right_shoulder_Y": -30}, "right_arm.upper_arm_rotation", 30),  # external
        ({"right_clavicle_joint_X": 15}, "right_arm.shoulder_raise", 14.98),
        ({"right_elbow_Z": 80}, "right_arm.lower_arm_flexion", 80),
        ({"left_elbow_Z": 110}, "left_arm.lower_arm_flexion", 110),
        ({"right_elbow_Y": 90}, "right_arm.wrist_twist", 0),  # palms to the thighs
        ({"left_elbow_Y": 150}, "left_arm.wrist_twist", 60),  # pronated
        ({"right_wrist_Z": 30}, "right_arm.wrist_flexion", 30),
        ({"right_wrist_Z": -20}, "right_arm.wrist_flexion", -20),
        ({"left_wrist_X": 15}, "left_arm.wrist_deviation", 15),
        ({"right_knee_Z": 45}, "right_leg.knee_flexion", 45),
    ],
)
def test_single_joint_moves_its_angle(
    full_body: Human, joints: dict[str, float], key: str, expected: float
) -> None:
    values = flat(body_angles(full_body, pose(full_body, **joints)))
    assert values[key] == pytest.approx(expected * DEG, abs=2e-4)
    # Nothing else of that part moves (the arm's wrist twist keeps its -90 deg offset).
    neutral = flat(body_angles(full_body, np.zeros(full_body.nq)))
    part = key.split(".", maxsplit=1)[0]
    moved = {
        k
        for k in values
        if k.startswith(part + ".") and abs(values[k] - neutral[k]) > 1e-9 and k != key
    }
    allowed = {
        "right_arm.upper_arm_elevation",
        "right_arm.upper_arm_abduction",
        "right_arm.upper_arm_flexion",
        "left_arm.upper_arm_elevation",
        "left_arm.upper_arm_flexion",
        "left_arm.upper_arm_abduction",
        "right_arm.hand_lateral",
        "left_arm.hand_lateral",
        "right_arm.hand_midline",
        "left_arm.hand_midline",
        "right_arm.elbow_height",
        "left_arm.elbow_height",
        "right_leg.foot_lift",
        "right_leg.knee_height",
    }
    assert moved <= allowed, moved - allowed


def test_upper_arm_is_measured_relative_to_the_trunk(full_body: Human) -> None:
    # Bending the trunk 40 deg forward with the arm hanging from it: the arm's world
    # direction tilts, but relative to the trunk it is not flexed.
    a = body_angles(full_body, pose(full_body, middle_lumbar_Z=40))
    assert a.trunk.flexion == pytest.approx(40 * DEG)
    assert a.right_arm is not None
    assert a.right_arm.upper_arm_flexion == pytest.approx(0.0, abs=1e-12)
    # The same world arm direction with an upright trunk is a 40 deg flexion.
    b = body_angles(full_body, pose(full_body, right_shoulder_Z=-40, middle_lumbar_Z=40))
    assert b.right_arm is not None
    assert b.right_arm.upper_arm_flexion == pytest.approx(-40 * DEG)


def test_arm_raised_sideways_counts_as_raised(full_body: Human) -> None:
    a = body_angles(full_body, pose(full_body, right_shoulder_X=90))
    arm = a.right_arm
    assert arm is not None
    assert arm.upper_arm_elevation == pytest.approx(90 * DEG)
    assert arm.upper_arm_abduction == pytest.approx(90 * DEG)
    assert arm.upper_arm_flexion == pytest.approx(90 * DEG)  # scored as raised, not hanging
    assert arm.elbow_height == pytest.approx(0.0, abs=1e-9)
    # A little behind the frontal plane it is still raised, not extended.
    b = body_angles(full_body, pose(full_body, right_shoulder_X=90, right_shoulder_Y=-5))
    assert b.right_arm is not None and b.right_arm.upper_arm_flexion > 80 * DEG


def test_neck_is_relative_to_the_thorax(full_body: Human) -> None:
    a = body_angles(full_body, pose(full_body, middle_lumbar_Z=30, middle_cervical_Z=-30))
    assert a.neck is not None
    assert a.trunk.flexion == pytest.approx(30 * DEG)
    assert a.neck.flexion == pytest.approx(-30 * DEG)  # head upright in the world, extended


def test_twist_angle_recovers_the_twist_of_swing_times_twist() -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        tau = rng.uniform(-3.0, 3.0)
        swing_axis = np.array([*rng.normal(size=2), 0.0])
        swing_axis /= np.linalg.norm(swing_axis)
        swing = pin.exp3(swing_axis * rng.uniform(-2.5, 2.5))
        rotation = swing @ pin.exp3(np.array([0.0, 0.0, tau]))
        assert twist_angle(rotation, [0.0, 0.0, 1.0]) == pytest.approx(tau, abs=1e-9)


# Invariance --------------------------------------------------------------------------------------


@pytest.mark.parametrize("yaw", [0.6, math.pi / 2, -2.5])
def test_angles_do_not_depend_on_the_models_global_yaw(full_body: Human, yaw: float) -> None:
    turned = yawed_copy(full_body, yaw, (0.4, -1.2, 0.3))
    q_test = pose(full_body, right_shoulder_Z=50)
    # The copy really is turned: the same posture puts the hand elsewhere in the world.
    p0 = full_body.frame_position(q_test, "right_grip")
    p1 = turned.frame_position(q_test, "right_grip")
    assert np.linalg.norm(p0 - p1) > 0.3
    for q in random_postures(full_body, 12, seed=7) + [q_test]:
        a, b = flat(body_angles(full_body, q)), flat(body_angles(turned, q))
        assert a.keys() == b.keys()
        for key in a:
            assert b[key] == pytest.approx(a[key], abs=1e-9), key
        assert rula(turned, q).to_dict()["scores"] == rula(full_body, q).to_dict()["scores"]
        assert reba(turned, q).score == reba(full_body, q).score
        assert owas(turned, q).code == owas(full_body, q).code


def test_scores_on_random_postures_compose_through_the_tables(human: Human) -> None:
    """Every grand score is the tables applied to its own sub-scores, at any posture.

    Random postures reach score combinations the worked examples do not; a sub-score
    passed to the wrong table, a missed adjustment or an out-of-range lookup fails here.
    """
    import importlib

    # The package exports functions named like the modules: import the modules themselves.
    rula_module = importlib.import_module("posture.ergonomics.rula")
    reba_module = importlib.import_module("posture.ergonomics.reba")
    owas_module = importlib.import_module("posture.ergonomics.owas")

    for q in random_postures(human, 25, seed=11):
        r, b, o = rula(human, q, load_kg=12.0), reba(human, q, load_kg=12.0), owas(human, q)
        assert r.table_a == rula_module.table_a(r.upper_arm, r.lower_arm, r.wrist, r.wrist_twist)
        assert r.table_b == rula_module.table_b(r.neck, r.trunk, r.legs)
        assert r.score_c == r.table_a + r.muscle_use + r.force_load
        assert r.grand_score == rula_module.table_c(r.score_c, r.score_d)
        assert r.action_level == rula_module.action_level(r.grand_score)
        assert 1 <= r.grand_score <= 7 and 1 <= r.action_level <= 4
        assert b.table_a == reba_module.table_a(b.trunk, b.neck, b.legs)
        assert b.table_b == reba_module.table_b(b.upper_arm, b.lower_arm, b.wrist)
        assert b.score_a == b.table_a + b.load_force
        assert b.score_b == b.table_b + b.coupling
        assert b.table_c == reba_module.table_c(b.score_a, b.score_b)
        assert b.score == b.table_c + b.activity
        assert (b.risk, b.action_level) == reba_module.risk(b.score)[:2]
        assert o.action_category == owas_module.action_category(o.back, o.arms, o.legs, o.load)
        assert o.code == f"{o.back}{o.arms}{o.legs}{o.load}"
        json.dumps({"r": r.to_dict(), "b": b.to_dict(), "o": o.to_dict()}, allow_nan=False)


# iowa15 and other models -------------------------------------------------------------------------


def test_iowa15_partial_mapping(iowa15: Human) -> None:
    a = body_angles(iowa15, "neutral")
    assert a.assumed_neutral == ("neck", "left_arm", "right_leg", "left_leg")
    for value in flat(a).values():
        if value not in (a.right_arm.hand_midline, a.right_arm.elbow_height):  # type: ignore[union-attr]
            assert value == pytest.approx(0.0, abs=1e-12)
    q = iowa15.neutral.copy()
    for name in ("q3", "q4", "q5", "q6"):
        q[iowa15.joint_index(name)] = 0.1
    q[iowa15.joint_index("q7")] = 0.04  # shoulder girdle up 4 cm
    q[iowa15.joint_index("q14")] = 0.3
    b = body_angles(iowa15, q)
    assert b.trunk.flexion == pytest.approx(0.4)
    assert b.right_arm is not None
    assert b.right_arm.shoulder_raise == pytest.approx(math.atan2(0.04, 0.18))
    assert b.right_arm.wrist_flexion == pytest.approx(0.3)
    assert b.right_arm.upper_arm_flexion == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(InvalidInput, match="no left arm"):
        rula(iowa15, q, side="left")
    assert rula(iowa15, q).side == "right"


def test_to_dict_is_json(full_body: Human) -> None:
    text = json.dumps(
        body_angles(full_body, random_postures(full_body, 1)[0]).to_dict(), allow_nan=False
    )
    back = json.loads(text)
    assert set(back) == {
        "human",
        "trunk",
        "neck",
        "right_arm",
        "left_arm",
        "right_leg",
        "left_leg",
        "assumed_neutral",
    }
