"""Every cost term: analytic gradients against finite differences, values against
independent evaluations, physical sanity, and option validation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from posture.costs import (
    COST_KINDS,
    CostTerm,
    DexterityCost,
    DiscomfortCost,
    EffortCost,
    JointLimitBarrier,
    Load,
    PotentialEnergyCost,
    TorqueCost,
)
from posture.exceptions import FrameNotFound, InvalidInput, JointNotFound, PostureError
from posture.humans import Human, data_dir, load_human
from tests.conftest import random_postures
from tests.utils import finite_difference

BOX = 5.0  # [kg]
G = 9.81  # [m/s^2], Pinocchio's default gravity


def _models() -> list[str]:
    names = ["full_body"]
    if (Path(data_dir("humans")) / "iowa15.toml").exists():
        try:
            load_human("iowa15")
            names.append("iowa15")
        except Exception:  # noqa: BLE001 - a model still being written is left out
            pass
    return names


MODELS = _models()
_HUMANS: dict[str, Human] = {}


@pytest.fixture(params=MODELS)
def model(request: pytest.FixtureRequest) -> Human:
    if request.param not in _HUMANS:
        _HUMANS[request.param] = load_human(request.param)
    return _HUMANS[request.param]


@pytest.fixture(scope="module")
def body() -> Human:
    return load_human("full_body")


def _hand(human: Human) -> str:
    """The hand frame of a model: a named grip, else the frame with the longest chain."""
    for name in ("right_grip", "right_fingertip", "right_hand", "hand", "end_effector"):
        if name in human.frame_names:
            return name
    return max(human.frame_names[1:], key=lambda f: len(human.chain(f)))


def _terms(human: Human) -> dict[str, CostTerm]:
    hand = _hand(human)
    joints = list(human.joint_names)
    return {
        "discomfort": DiscomfortCost(),
        "discomfort_p1.5_custom": DiscomfortCost(
            exponent=1.5,
            weights={joints[0]: [3.0, 0.5], joints[-1]: 2.0},
            neutral={joints[1]: 0.1},
        ),
        "effort": EffortCost(weights={joints[0]: 4.0}),
        "effort_p3": EffortCost(exponent=3.0),
        "potential_energy": PotentialEnergyCost(),
        "torque_gravity": TorqueCost(),
        "torque_box": TorqueCost(loads=[{"frame": hand, "mass": BOX}]),
        "torque_force_moment_p1_normalized": TorqueCost(
            loads=[{"frame": hand, "force": [10.0, -20.0, -30.0], "moment": [1.0, -2.0, 3.0]}],
            exponent=1.0,
            # A model without joint strengths (e.g. a DH table) cannot normalise.
            normalize=bool(np.all(np.asarray(human.model.effortLimit) > 0.0)),
        ),
        "dexterity": DexterityCost(frame=hand),
        "dexterity_inverse": DexterityCost(frame=hand, form="inverse"),
        "barrier": JointLimitBarrier(rho_0=0.4),
        "barrier_fraction_pure": JointLimitBarrier(rho_0_fraction=0.2, rho_min=0.0),
    }


def _fd_check(term: CostTerm, human: Human, q: np.ndarray) -> None:
    analytic = term.gradient(human.kinematics(q))
    numeric = finite_difference(lambda x: term.value(human.kinematics(x)), q)
    err = float(np.max(np.abs(analytic - numeric)))
    scale = float(np.max(np.abs(numeric)))
    assert err < 1e-7 or err < 1e-5 * scale, (err, scale)


@pytest.mark.parametrize("name", list(_terms(load_human("full_body"))))
def test_gradient_matches_finite_differences(model: Human, name: str) -> None:
    postures = random_postures(model, 3, seed=7)
    term = _terms(model)[name].bind(model, postures[0])
    near_neutral = model.neutral + 0.01 * (0.5 * (model.lower + model.upper) - model.neutral)
    # With exponent 1 a term has kinks where a component changes sign, which happens near
    # neutral; finite differences across a kink say nothing about the gradient.
    extra = [] if getattr(term, "exponent", 2.0) == 1.0 else [near_neutral]
    for q in postures[1:] + extra:
        _fd_check(term, model, q)


def test_barrier_gradient_near_and_beyond_limits(model: Human) -> None:
    term = JointLimitBarrier(rho_0=0.2, rho_min=0.01).bind(model, model.neutral)
    mid = 0.5 * (model.lower + model.upper)
    for offset in (0.15, 0.03, 0.005, -0.02):  # inside rho_0, rho_min, beyond the limit
        q = mid.copy()
        q[::2] = model.lower[::2] + offset
        q[1::2] = model.upper[1::2] - offset
        _fd_check(term, model, q)


def test_gradients_have_the_right_size(model: Human) -> None:
    q = random_postures(model, 1, seed=3)[0]
    for term in _terms(model).values():
        bound = term.bind(model, model.neutral)
        assert bound.gradient(model.kinematics(q)).shape == (model.model.nv,)


# Zeros and minima ----------------------------------------------------------------------


def test_discomfort_is_zero_at_neutral_and_positive_elsewhere(model: Human) -> None:
    term = DiscomfortCost().bind(model, model.neutral)
    assert term.value(model.kinematics(model.neutral)) == 0.0
    assert np.all(term.gradient(model.kinematics(model.neutral)) == 0.0)
    for q in random_postures(model, 3, seed=1):
        assert term.value(model.kinematics(q)) > 0.0


def test_discomfort_p1_subgradient_is_zero_at_neutral(model: Human) -> None:
    term = DiscomfortCost(exponent=1).bind(model, model.neutral)
    assert np.all(term.gradient(model.kinematics(model.neutral)) == 0.0)


def test_discomfort_uses_below_and_above_weights(body: Human) -> None:
    i = body.joint_index("middle_lumbar_Z")  # [100, 10] in full_body.toml
    term = DiscomfortCost().bind(body, body.neutral)
    q = body.neutral.copy()
    q[i] = body.neutral[i] - 0.2
    below = term.value(body.kinematics(q))
    q[i] = body.neutral[i] + 0.2
    above = term.value(body.kinematics(q))
    assert below == pytest.approx(body.weights_below[i] * 0.04)
    assert above == pytest.approx(body.weights_above[i] * 0.04)
    assert below == pytest.approx(10.0 * above)


def test_effort_is_zero_at_initial(model: Human) -> None:
    q0, q = random_postures(model, 2, seed=5)
    term = EffortCost().bind(model, q0)
    assert term.value(model.kinematics(q0)) == 0.0
    assert term.value(model.kinematics(q)) == pytest.approx(float(np.sum((q - q0) ** 2)))


def test_effort_reference_option_overrides_initial(model: Human) -> None:
    q0, q = random_postures(model, 2, seed=6)
    term = EffortCost(reference=list(q)).bind(model, q0)
    assert term.value(model.kinematics(q)) == 0.0


def test_potential_energy_is_zero_at_initial_and_matches_the_com(model: Human) -> None:
    q0, q = random_postures(model, 2, seed=8)
    term = PotentialEnergyCost().bind(model, q0)
    assert term.value(model.kinematics(q0)) == pytest.approx(0.0, abs=1e-12)
    # Independently: (moving mass) g (z_com(q) - z_com(q0)); the fixed root cancels.
    data = model.model.createData()
    mass = pin.computeTotalMass(model.model)
    dz = pin.centerOfMass(model.model, data, q)[2] - pin.centerOfMass(model.model, data, q0)[2]
    assert term.value(model.kinematics(q)) == pytest.approx(mass * G * dz, rel=1e-9)


def test_potential_energy_gradient_is_the_gravity_torque(model: Human) -> None:
    q = random_postures(model, 1, seed=9)[0]
    term = PotentialEnergyCost().bind(model, model.neutral)
    data = model.model.createData()
    expected = pin.computeGeneralizedGravity(model.model, data, q)
    np.testing.assert_allclose(term.gradient(model.kinematics(q)), expected, atol=1e-12)


def test_torque_without_load_is_the_gravity_torque(model: Human) -> None:
    term = TorqueCost().bind(model, model.neutral)
    data = model.model.createData()
    for q in random_postures(model, 2, seed=10):
        gravity = pin.computeGeneralizedGravity(model.model, data, q)
        np.testing.assert_allclose(term.torques(model.kinematics(q)), gravity, atol=1e-9)
        assert term.value(model.kinematics(q)) == pytest.approx(float(gravity @ gravity))


def _direct_torque(human: Human, q: np.ndarray, frame: str, wrench: np.ndarray):
    """g(q) - J^T F from Pinocchio's gravity and frame Jacobian, on fresh data."""
    model = human.model
    data = model.createData()
    fid = model.getFrameId(frame)
    jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    return pin.computeGeneralizedGravity(model, data, q) - jac.T @ wrench


def test_torque_with_hand_load_matches_direct_evaluation(model: Human) -> None:
    hand = _hand(model)
    wrench = np.array([10.0, -20.0, -30.0, 1.0, -2.0, 3.0])
    term = TorqueCost(loads=[{"frame": hand, "force": wrench[:3], "moment": wrench[3:]}]).bind(
        model, model.neutral
    )
    box = TorqueCost(loads=[Load(frame=hand, mass=BOX)]).bind(model, model.neutral)
    weight = np.array([0.0, 0.0, -BOX * G, 0.0, 0.0, 0.0])
    for q in random_postures(model, 2, seed=11):
        kin = model.kinematics(q)
        np.testing.assert_allclose(
            term.torques(kin), _direct_torque(model, q, hand, wrench), atol=1e-9
        )
        np.testing.assert_allclose(
            box.torques(kin), _direct_torque(model, q, hand, weight), atol=1e-9
        )


def test_torque_options_normalize_joints_and_weights(body: Human) -> None:
    q = random_postures(body, 1, seed=12)[0]
    kin = body.kinematics(q)
    tau = TorqueCost().bind(body, body.neutral).torques(kin)
    limit = np.array(body.model.effortLimit)
    joints = ["right_shoulder_Z", "right_elbow_Z"]
    idx = [body.joint_index(j) for j in joints]
    term = TorqueCost(normalize=True, joints=joints, weights={joints[1]: 3.0})
    expected = (tau[idx[0]] / limit[idx[0]]) ** 2 + 3.0 * (tau[idx[1]] / limit[idx[1]]) ** 2
    assert term.bind(body, body.neutral).value(kin) == pytest.approx(expected)
    p1 = TorqueCost(exponent=1, joints=joints).bind(body, body.neutral).value(kin)
    assert p1 == pytest.approx(float(np.sum(np.abs(tau[idx]))))


def test_box_in_the_hand_increases_the_shoulder_torque(body: Human) -> None:
    # Arm raised forward to shoulder height: the box hangs on a 0.64 m lever.
    q = body.posture({"right_shoulder_Z": math.pi / 2})
    kin = body.kinematics(q)
    i = body.joint_index("right_shoulder_Z")
    empty = TorqueCost().bind(body, q).torques(kin)[i]
    loaded = TorqueCost(loads=[{"frame": "right_grip", "mass": BOX}]).bind(body, q)
    lever = kin.position("right_grip") - kin.position("right_shoulder")
    horizontal = float(np.hypot(lever[0], lever[1]))
    extra = abs(loaded.torques(kin)[i]) - abs(empty)
    assert horizontal > 0.5
    assert extra == pytest.approx(BOX * G * horizontal, rel=0.05)
    assert loaded.value(kin) > TorqueCost().bind(body, q).value(kin)


def test_dexterity_is_smaller_near_the_stretched_arm_singularity(body: Human) -> None:
    arm = [n for n in body.joint_names if n.startswith(("right_shoulder", "right_elbow"))] + [
        "right_wrist_Z",
        "right_wrist_X",
    ]
    term = DexterityCost(frame="right_grip", joints=arm).bind(body, body.neutral)
    stretched = body.posture({"right_shoulder_Z": 1.2, "right_elbow_Z": 0.0})
    bent = body.posture({"right_shoulder_Z": 1.2, "right_elbow_Z": 1.4})
    m_stretched = term.manipulability(body.kinematics(stretched))
    m_bent = term.manipulability(body.kinematics(bent))
    assert m_stretched < 0.2 * m_bent
    assert term.value(body.kinematics(bent)) < term.value(body.kinematics(stretched))
    inverse = DexterityCost(frame="right_grip", joints=arm, form="inverse")
    inverse = inverse.bind(body, body.neutral)
    assert inverse.value(body.kinematics(bent)) < inverse.value(body.kinematics(stretched))


def test_dexterity_matches_yoshikawa_from_the_frame_jacobian(model: Human) -> None:
    hand = _hand(model)
    q = random_postures(model, 1, seed=13)[0]
    data = model.model.createData()
    fid = model.model.getFrameId(hand)
    jac = pin.computeFrameJacobian(model.model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    cols = list(model.chain(hand))
    expected = math.sqrt(np.linalg.det(jac[:3, cols] @ jac[:3, cols].T))
    term = DexterityCost(frame=hand).bind(model, model.neutral)
    assert term.manipulability(model.kinematics(q)) == pytest.approx(expected)
    assert term.value(model.kinematics(q)) == pytest.approx(-expected)


def test_barrier_is_zero_mid_range_and_grows_toward_a_limit(body: Human) -> None:
    i = body.joint_index("right_shoulder_X")
    term = JointLimitBarrier().bind(body, body.neutral)
    mid = body.posture({"right_shoulder_X": 1.0, "right_elbow_Z": 1.0, "left_elbow_Z": 1.0,
                        "right_knee_Z": 1.0, "left_knee_Z": 1.0})  # fmt: skip
    assert term.value(body.kinematics(mid)) == 0.0
    assert np.all(term.gradient(body.kinematics(mid)) == 0.0)
    values, slopes = [], []
    for rho in (0.2, 0.09, 0.05, 0.02, 0.005, 0.0005, 0.0, -0.01):
        q = mid.copy()
        q[i] = body.lower[i] + rho
        kin = body.kinematics(q)
        values.append(term.value(kin))
        slopes.append(term.gradient(kin)[i])
    assert values[0] == 0.0
    assert np.all(np.diff(values) > 0.0)
    assert all(np.isfinite(values))  # rho_min continues the barrier past the limit
    assert all(s < 0.0 for s in slopes[1:])  # pushes q up, away from the lower limit


def test_barrier_joint_forces_are_khatib_eqs_27_28(body: Human) -> None:
    eta, rho0 = 2.0, 0.3
    term = JointLimitBarrier(eta=eta, rho_0=rho0, joints=["right_elbow_Z"])
    term = term.bind(body, body.neutral)
    i = body.joint_index("right_elbow_Z")
    for rho in (0.05, 0.2):
        q = body.neutral.copy()
        q[i] = body.lower[i] + rho  # near the lower limit, far from the upper one
        kin = body.kinematics(q)
        forces = term.joint_forces(kin)
        assert forces[i] == pytest.approx(eta * (1 / rho - 1 / rho0) / rho**2)
        assert term.value(kin) == pytest.approx(0.5 * eta * (1 / rho - 1 / rho0) ** 2)
        assert np.count_nonzero(forces) == 1
        q[i] = body.upper[i] - rho
        assert term.joint_forces(body.kinematics(q))[i] == pytest.approx(
            -eta * (1 / rho - 1 / rho0) / rho**2
        )


def test_pure_barrier_is_infinite_on_a_limit(body: Human) -> None:
    term = JointLimitBarrier(rho_min=0.0).bind(body, body.neutral)
    # full_body's neutral has the elbows and knees on their lower limit (0 rad).
    assert term.value(body.kinematics(body.neutral)) == math.inf
    finite = JointLimitBarrier().bind(body, body.neutral)
    assert math.isfinite(finite.value(body.kinematics(body.neutral)))


# Options ---------------------------------------------------------------------------------


def test_task_file_style_options_build_and_bind(body: Human) -> None:
    raw = {
        "discomfort": {"weight": 2.0, "weights": {"right_elbow_Z": [1.0, 3.0]}},
        "effort": {"weights": {"right_elbow_Z": 2.0}, "exponent": 1.0},
        "potential_energy": {"reference": {"right_shoulder_Z": 0.5}},
        "torque": {"loads": [{"frame": "right_grip", "mass": 5.0}], "normalize": True},
        "dexterity": {"frame": "right_grip", "form": "inverse"},
        "joint_limit_barrier": {"eta": 0.5, "rho_0": 0.2, "joints": ["right_elbow_Z"]},
    }
    q = random_postures(body, 1, seed=14)[0]
    for kind, options in raw.items():
        term = COST_KINDS[kind](**options).bind(body, body.neutral)
        assert math.isfinite(term.value(body.kinematics(q)))
        assert term.weight == options.get("weight", 1.0)


@pytest.mark.parametrize("kind", sorted(COST_KINDS))
@pytest.mark.parametrize("weight", [-1.0, math.nan, math.inf, "heavy"])
def test_bad_weight_is_rejected(kind: str, weight: object) -> None:
    extra = {"frame": "right_grip"} if kind == "dexterity" else {}
    with pytest.raises(InvalidInput, match=r"^weight: "):
        COST_KINDS[kind](weight=weight, **extra)


@pytest.mark.parametrize(
    ("build", "error", "pattern"),
    [
        (lambda: DiscomfortCost(weights={"right_elbow_Z": -1.0}), InvalidInput,
         r"^weights\.right_elbow_Z: must be >= 0"),
        (lambda: DiscomfortCost(weights={"right_elbow_Z": [1.0, 2.0, 3.0]}), InvalidInput,
         r"^weights\.right_elbow_Z: a weight pair is \[below, above\]"),
        (lambda: DiscomfortCost(weights={"right_elbow_Z": [1.0, math.nan]}),
         InvalidInput, r"^weights\.right_elbow_Z: nan is not a finite number"),
        (lambda: DiscomfortCost(neutral={"right_elbow_Z": math.nan}), InvalidInput,
         r"^neutral\.right_elbow_Z: nan is not a finite number"),
        (lambda: DiscomfortCost(neutral="upright"), InvalidInput, r"^neutral: expected"),
        (lambda: DiscomfortCost(exponent=0.5), InvalidInput, r"^exponent: must be >= 1"),
        (lambda: EffortCost(weights={"right_elbow_Z": [1.0, 2.0]}), InvalidInput,
         r"^weights\.right_elbow_Z: expected a number"),
        (lambda: EffortCost(reference=[0.0, math.inf]), InvalidInput,
         r"^reference\.1: inf is not a finite number"),
        (lambda: PotentialEnergyCost(reference={"right_elbow_Z": "up"}), InvalidInput,
         r"^reference\.right_elbow_Z: expected a number"),
        (lambda: TorqueCost(loads=[{"frame": "right_grip"}]), InvalidInput,
         r"^loads\.0\.force: a load needs a force, a mass or a moment"),
        (lambda: TorqueCost(loads=[{"frame": "right_grip", "mass": 5, "force": [0, 0, 1]}]),
         InvalidInput, r"^loads\.0\.force: give a force or a mass, not both"),
        (lambda: TorqueCost(loads=[{"frame": "right_grip", "force": [0, math.nan, 0]}]),
         InvalidInput, r"^loads\.0\.force: .* not finite"),
        (lambda: TorqueCost(loads=[{"frame": "right_grip", "force": [0, 1]}]),
         InvalidInput, r"^loads\.0\.force: expected 3 numbers"),
        (lambda: TorqueCost(loads=[{"frame": "right_grip", "mass": -5}]), InvalidInput,
         r"^loads\.0\.mass: must be >= 0"),
        (lambda: TorqueCost(loads=[{"frame": "right_grip", "mas": 5}]), InvalidInput,
         r"^loads\.0\.mas: unknown load option; valid options: frame, force, mass"),
        (lambda: TorqueCost(loads=[{"mass": 5}]), InvalidInput,
         r"^loads\.0\.frame: a load needs"),
        (lambda: TorqueCost(loads=[5.0]), InvalidInput, r"^loads\.0: expected a table"),
        (lambda: TorqueCost(normalize="yes"), InvalidInput, r"^normalize: expected"),
        (lambda: TorqueCost(joints="right_elbow_Z"), InvalidInput,
         r"^joints: expected a list of joint names"),
        (lambda: TorqueCost(joints=[]), InvalidInput, r"^joints: the list .* is empty"),
        (lambda: DexterityCost(frame="right_grip", form="squared"), InvalidInput,
         r"^form: 'squared' is not one of negative, inverse"),
        (lambda: DexterityCost(frame="right_grip", epsilon=0.0), InvalidInput,
         r"^epsilon: must be > 0"),
        (lambda: JointLimitBarrier(eta=math.nan), InvalidInput, r"^eta: nan is not"),
        (lambda: JointLimitBarrier(rho_0=-0.1), InvalidInput, r"^rho_0: must be > 0"),
        (lambda: JointLimitBarrier(rho_0=0.1, rho_min=0.1), InvalidInput,
         r"^rho_min: must be < rho_0"),
        (lambda: JointLimitBarrier(rho_0_fraction=0.7), InvalidInput,
         r"^rho_0_fraction: must be in \(0, 0.5\]"),
        (lambda: JointLimitBarrier(joints=["right_elbow_Z", "right_elbow_Z"]),
         InvalidInput, r"^joints: joint 'right_elbow_Z' is listed twice"),
    ],
)  # fmt: skip
def test_bad_options_are_rejected_with_the_field_named(build, error, pattern) -> None:
    with pytest.raises(error, match=pattern):
        build()


@pytest.mark.parametrize(
    ("term", "error", "pattern"),
    [
        (DiscomfortCost(weights={"right_elbo_Z": 2.0}), JointNotFound,
         r"^weights: unknown joint 'right_elbo_Z'; .*valid joints: "),
        (DiscomfortCost(neutral={"spine": 0.1}), JointNotFound,
         r"^neutral: unknown joint 'spine'"),
        (DiscomfortCost(neutral=[0.0] * 5), InvalidInput,
         r"^neutral: expected 36 values .*got 5"),
        (DiscomfortCost(weights=[1.0] * 35), InvalidInput,
         r"^weights: expected 36 weights .*got 35"),
        (EffortCost(weights={"knee": 1.0}), JointNotFound, r"^weights: unknown joint"),
        (EffortCost(reference=[0.0] * 37), InvalidInput, r"^reference: expected 36"),
        (PotentialEnergyCost(reference={"knee": 1.0}), JointNotFound,
         r"^reference: unknown joint 'knee'"),
        (TorqueCost(loads=[{"frame": "right_hand_grip", "mass": 5.0}]), FrameNotFound,
         r"^loads\.0\.frame: unknown frame 'right_hand_grip'; .*valid frames: "),
        (TorqueCost(joints=["right_elbow"]), JointNotFound, r"^joints: unknown joint"),
        (TorqueCost(weights=[1.0, 2.0]), InvalidInput, r"^weights: expected 36"),
        (DexterityCost(frame="right_thumb"), FrameNotFound,
         r"^frame: unknown frame 'right_thumb'"),
        (DexterityCost(frame="right_grip", joints=["left_elbow_Z", "right_elbow_Z",
                                                   "right_wrist_Z"]),
         InvalidInput, r"^joints: 'left_elbow_Z' does not move frame 'right_grip'"),
        (DexterityCost(frame="right_grip", joints=["right_elbow_Z", "right_wrist_Z"]),
         InvalidInput, r"^joints: a 3-D manipulability needs at least 3 joints"),
        (JointLimitBarrier(joints=["elbow"]), JointNotFound,
         r"^joints: unknown joint 'elbow'"),
        (JointLimitBarrier(rho_0_fraction=0.001, rho_min=0.01), InvalidInput,
         r"^rho_0_fraction: joint '.*' gets rho_0 = "),
    ],
)  # fmt: skip
def test_bad_options_are_rejected_when_bound(body: Human, term, error, pattern) -> None:
    with pytest.raises(error, match=pattern):
        term.bind(body, body.neutral)


def test_unbound_or_foreign_terms_refuse_to_evaluate(body: Human) -> None:
    with pytest.raises(PostureError, match="not bound"):
        DiscomfortCost().value(body.kinematics(body.neutral))
    other = load_human("full_body")
    term = PotentialEnergyCost().bind(other, other.neutral)
    with pytest.raises(InvalidInput, match="bound to human"):
        term.value(body.kinematics(body.neutral))


def test_normalize_needs_joint_strengths() -> None:
    human = load_human("full_body")
    human.model.effortLimit[human.joint_index("right_elbow_Z")] = 0.0
    with pytest.raises(InvalidInput, match=r"^normalize: joint 'right_elbow_Z'"):
        TorqueCost(normalize=True).bind(human, human.neutral)
    TorqueCost(normalize=True, joints=["right_shoulder_Z"]).bind(human, human.neutral)


# Properties ------------------------------------------------------------------------------

_FULL_BODY = load_human("full_body")
_DEVIATION = st.one_of(
    st.just(0.0),
    st.floats(1e-6, 3.0),
    st.floats(-3.0, -1e-6),
)


@settings(max_examples=150, deadline=None)
@given(
    deviation=st.lists(_DEVIATION, min_size=36, max_size=36),
    exponent=st.sampled_from([1.0, 1.5, 2.0, 3.0]),
    weights=st.lists(
        st.tuples(st.floats(0.01, 100.0), st.floats(0.01, 100.0)),
        min_size=36,
        max_size=36,
    ),
)
def test_discomfort_is_nonnegative_and_zero_only_at_neutral(
    deviation: list[float], exponent: float, weights: list[tuple[float, float]]
) -> None:
    human = _FULL_BODY
    q = human.neutral + np.array(deviation)
    for term in (
        DiscomfortCost(exponent=exponent),
        DiscomfortCost(exponent=exponent, weights=[list(w) for w in weights]),
    ):
        value = term.bind(human, human.neutral).value(human.kinematics(q))
        assert value >= 0.0
        assert (value == 0.0) == bool(np.all(q == human.neutral))
