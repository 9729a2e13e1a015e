"""Body mappings: the catalogue's frames, and the errors of missing or malformed ones."""

from __future__ import annotations

import pytest

from posture.ergonomics import (
    BODY_FRAMES,
    BodyFrames,
    body_angles,
)
from posture.ergonomics.frames import ArmFrames
from posture.exceptions import HumanModelError, InvalidInput
from posture.humans import Human
from tests.ergonomics import DEG, pose


def test_model_without_mapping_is_a_clear_error(full_body: Human) -> None:
    other = Human("my_model", full_body.model)
    with pytest.raises(HumanModelError, match="no body-frame mapping") as err:
        body_angles(other, other.neutral)
    assert "full_body" in str(err.value) and "iowa15" in str(err.value)
    # Giving the mapping makes any model work.
    a = body_angles(other, pose(full_body, right_shoulder_Z=30), BODY_FRAMES["full_body"])
    assert a.right_arm is not None
    assert a.right_arm.upper_arm_flexion == pytest.approx(30 * DEG)


def test_mapping_with_missing_frames_is_an_error(full_body: Human) -> None:
    arm = ArmFrames("right_shoulder", "right_elbow", "nowhere", "a", "b", "c")
    frames = BodyFrames(thorax="middle_thorax", right_arm=arm)
    with pytest.raises(HumanModelError, match="nowhere"):
        body_angles(full_body, "neutral", frames)
    with pytest.raises(InvalidInput, match="palms"):
        BodyFrames(thorax="middle_thorax", right_arm=arm, palms="up")  # type: ignore[arg-type]
    with pytest.raises(InvalidInput, match="at least one arm"):
        BodyFrames(thorax="middle_thorax")
