"""Discomfort reproduces the ten GA-DOT discomfort values of Mi et al. 2004, Table 1.

The postures are the q vectors Mi et al. print for their 15-DOF torso-shoulder-arm model
(q1..q15, radians; targets in cm), the expected values are their Table 1. Their weights are
10 on q1, q2; 100 below and 10 above neutral on q3..q6 (spine extension vs flexion); 50 on
q7; 50 above and 1 below on q9; 1 elsewhere; q^N is 0 except q10 = pi/2, q13 = -pi/2. Their
eq. 1 prints |q - q^N|, but only the weighted squares reproduce the table.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from posture.costs import DiscomfortCost
from posture.humans import Human, data_dir, load_human

# Point -> (q1..q15 [rad], Table 1 GA-DOT discomfort).
MI2004 = {
    1: (
        [.0847, -.0007, .0407, .0091, .0567, .0820, -.0019, .0075, .0110, .3465, .5328,
         -.4244, -1.4772, -.1081, .1557],
        2.2022,
    ),
    2: (
        [.1022, -.1310, -.0235, .0198, .0014, .0072, -.0112, .0444, -.7829, -.1346,
         1.3475, -1.2451, -1.4099, -.1625, -.3101],
        7.3800,
    ),
    3: (
        [.3087, -.2618, .0510, .0843, .0416, .0020, .0022, .2022, -.2543, -1.4352, .3640,
         -1.1986, -1.2240, -.3469, .3487],
        12.8254,
    ),
    4: (
        [-.0713, .0075, .1673, .0884, .1153, .0497, .0097, .0760, -.6950, 1.9193, -.2518,
         .0000, -2.3357, .4159, -.2897],
        2.0873,
    ),
    5: (
        [.0135, .0206, .1265, .0720, .1204, .0805, .0021, -.0005, -.8226, 1.9184, -.5517,
         -.0003, -1.7336, .1164, -.1126],
        1.5824,
    ),
    6: (
        [-.0871, -.0053, .0546, .0661, .0340, .0676, .0074, .0200, -.7906, 1.5271,
         -.4086, -.1063, -1.5175, .0095, .2451],
        1.0783,
    ),
    7: (
        [-.0120, -.0348, .0052, .0096, .0344, .0022, .0016, .0265, -.0643, .9742, -.1020,
         -.5219, -1.7381, -.0602, .1526],
        0.7253,
    ),
    8: (
        [.1634, -.2485, .0292, .0468, .0703, .0418, -.0048, .0400, -.1602, .3555, .1484,
         -1.0230, -1.0510, .0806, -.0517],
        3.8352,
    ),
    9: (
        [.0568, -.0618, .0135, .0030, -.0030, -.0056, -.0103, .0795, -.0314, 1.2111,
         .3822, -.3199, -1.7188, -.0346, -.0813],
        0.4966,
    ),
    10: (
        [.2311, .0104, .2571, .0849, .1081, -.0150, .0203, -.3032, -.0402, 1.9117,
         1.2721, -.0113, -1.6577, .0791, .3176],
        3.3709,
    ),
}  # fmt: skip

TOLERANCE = 5e-4  # 0.05 % relative; the printed q have 4 decimals


def _chain_model(n: int) -> pin.Model:
    """A serial chain of n revolute joints q1..qn (kinematics are irrelevant here)."""
    model = pin.Model()
    parent = 0
    for i in range(n):
        parent = model.addJoint(
            parent,
            pin.JointModelRZ(),
            pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1])),
            f"q{i + 1}",
            np.array([100.0]),
            np.array([10.0]),
            np.array([-math.pi]),
            np.array([math.pi]),
        )
    return model


def _mi_human(*, with_defaults: bool) -> Human:
    model = _chain_model(15)
    if not with_defaults:
        return Human(name="chain15", model=model)
    neutral = np.zeros(15)
    neutral[9], neutral[12] = math.pi / 2, -math.pi / 2
    below, above = np.ones(15), np.ones(15)
    below[0:2] = above[0:2] = 10.0
    below[2:6], above[2:6] = 100.0, 10.0
    below[6] = above[6] = 50.0
    below[8], above[8] = 1.0, 50.0
    return Human(
        name="mi15",
        model=model,
        neutral=neutral,
        weights_below=below,
        weights_above=above,
    )


def _discomfort(term: DiscomfortCost, human: Human, q: list[float]) -> float:
    bound = term.bind(human, human.neutral)
    return bound.value(human.kinematics(np.array(q)))


@pytest.mark.parametrize("point", sorted(MI2004))
def test_human_defaults_reproduce_table_1(point: int) -> None:
    human = _mi_human(with_defaults=True)
    q, expected = MI2004[point]
    value = _discomfort(DiscomfortCost(), human, q)
    assert value == pytest.approx(expected, rel=TOLERANCE)


@pytest.mark.parametrize("point", sorted(MI2004))
def test_options_reproduce_table_1(point: int) -> None:
    # The same setup given as task-file options on a human with plain defaults.
    human = _mi_human(with_defaults=False)
    assert np.all(human.neutral == 0.0) and np.all(human.weights_below == 1.0)
    term = DiscomfortCost(
        neutral={"q10": math.pi / 2, "q13": -math.pi / 2},
        weights={
            "q1": 10.0,
            "q2": 10.0,
            "q3": [100.0, 10.0],
            "q4": [100.0, 10.0],
            "q5": [100.0, 10.0],
            "q6": [100.0, 10.0],
            "q7": 50.0,
            "q9": [1.0, 50.0],
        },
    )
    q, expected = MI2004[point]
    assert _discomfort(term, human, q) == pytest.approx(expected, rel=TOLERANCE)


def test_printed_eq_1_with_absolute_values_does_not_reproduce_table_1() -> None:
    # Why the default exponent is 2: |q - q^N| (exponent 1) is far from every value.
    human = _mi_human(with_defaults=True)
    for q, expected in MI2004.values():
        value = _discomfort(DiscomfortCost(exponent=1.0), human, q)
        assert abs(value - expected) / expected > 0.05


@pytest.mark.parametrize("point", sorted(MI2004))
def test_iowa15_default_weights_reproduce_table_1(point: int) -> None:
    from posture.humans.dh import load_dh_file

    human = load_human("iowa15")
    assert human.nq == 15
    # The model's q7 and q8 are prismatic in metres (the paper prints cm): use the postures
    # the model file stores in model units; its weights are scaled to match.
    paper = load_dh_file(Path(data_dir("humans")) / "iowa15.toml").extras["paper_frame"]
    q = np.array(paper["postures"][point - 1])
    _, expected = MI2004[point]
    assert _discomfort(DiscomfortCost(), human, q) == pytest.approx(expected, rel=TOLERANCE)
