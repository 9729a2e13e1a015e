"""Loading humans: the catalogue, user URDFs, presets and scaling by stature, mass, sex."""

from __future__ import annotations

import numpy as np
import pytest

from posture.exceptions import (
    HumanModelError,
    InvalidInput,
    UnknownHuman,
)
from posture.humans import Human, load_human


def test_unknown_human_lists_choices() -> None:
    with pytest.raises(UnknownHuman, match="full_body.*iowa15"):
        load_human("robot_that_does_not_exist")
    with pytest.raises(HumanModelError, match="does not exist"):
        load_human("missing_file.urdf")


def test_user_urdf(tmp_path) -> None:
    from posture.humans import example_robot_data_file

    urdf = example_robot_data_file("human_description/robots/human.urdf")
    human = load_human(str(urdf))
    assert human.nq == 36 and human.name == "human"


def _reach(human: Human) -> float:
    q = human.neutral
    return float(
        np.linalg.norm(
            human.frame_position(q, "right_shoulder") - human.frame_position(q, "right_fingertip")
        )
    )


def test_scaling_follows_stature_and_mass(full_body: Human) -> None:
    tall = load_human("full_body", stature=1.90, mass=90.0, sex="male")
    short = load_human("full_body", stature=1.60, mass=55.0, sex="male")
    assert tall.total_mass == pytest.approx(90.0, abs=1e-9)
    assert short.total_mass == pytest.approx(55.0, abs=1e-9)
    assert _reach(tall) / _reach(short) == pytest.approx(1.90 / 1.60, rel=1e-9)
    assert _reach(full_body) == pytest.approx(_reach(load_human("full_body", sex="male")))
    female = load_human("full_body", preset="female_p5")
    assert female.body.sex == "female" and female.total_mass == pytest.approx(female.body.mass)
    assert _reach(female) < _reach(load_human("male_p50")) < _reach(load_human("male_p95"))
    # The scaled human still stands: the head top sits at its share of the stature.
    head = female.frame_position(female.neutral, "head_top")[2]
    foot = female.frame_position(female.neutral, "right_foot")[2]
    assert 0.75 * 1.528 < head - foot < 1.528


def test_bad_scaling_inputs() -> None:
    with pytest.raises(InvalidInput, match="stature"):
        load_human("full_body", stature=0.0)
    with pytest.raises(InvalidInput, match="sex"):
        load_human("full_body", sex="x")
    with pytest.raises(UnknownHuman, match="female_p5"):
        load_human("full_body", preset="female_p7")
