"""MotionSettings and the task file's [motion] table: defaults, validation, error fields."""

from __future__ import annotations

import pytest

from posture.exceptions import InvalidInput, TaskFileError
from posture.motion import MotionSettings, motion_settings_from_spec


def test_settings_errors():
    with pytest.raises(InvalidInput, match="v_max: must be > 0"):
        MotionSettings(v_max=0.0)
    with pytest.raises(InvalidInput, match="avoidance: 'around' is not one of direct"):
        MotionSettings(avoidance="around")
    with pytest.raises(InvalidInput, match="k_v dt > 1"):
        MotionSettings(k_v=300.0)
    with pytest.raises(InvalidInput, match="joint_limits: 'soft' is not one of null_space"):
        MotionSettings(joint_limits="soft")
    with pytest.raises(InvalidInput, match="obstacle_speed: 'fast' is not one of limited, free"):
        MotionSettings(obstacle_speed="fast")
    with pytest.raises(InvalidInput, match="max_condition: must be >= 1"):
        MotionSettings(max_condition=0.5)


def test_motion_table():
    settings = motion_settings_from_spec({"v_max": 0.5, "avoidance": "null_space", "rate": 500})
    assert settings.v_max == 0.5 and settings.rate == 500.0 and settings.avoidance == "null_space"
    assert motion_settings_from_spec(None) == MotionSettings()
    assert MotionSettings().obstacle_speed == "limited"
    assert motion_settings_from_spec({"obstacle_speed": "free"}).obstacle_speed == "free"
    with pytest.raises(TaskFileError, match="'slow' is not one of limited, free") as info:
        motion_settings_from_spec({"obstacle_speed": "slow"}, source="t.toml")
    assert info.value.field == "motion.obstacle_speed"
    with pytest.raises(TaskFileError, match="unknown field; valid fields: v_max") as info:
        motion_settings_from_spec({"speed": 1.0})
    assert info.value.field == "motion.speed"
    with pytest.raises(TaskFileError, match="must be > 0") as info:
        motion_settings_from_spec({"k_p": -1.0}, source="t.toml")
    assert info.value.field == "motion.k_p" and str(info.value).startswith("t.toml: motion.k_p")


def test_via_and_stall_settings_errors():
    with pytest.raises(InvalidInput, match="via: point 0: expected 3 numbers"):
        MotionSettings(via=[[0.1, 0.2]])
    with pytest.raises(InvalidInput, match="via: expected a list of"):
        MotionSettings(via="above")
    with pytest.raises(InvalidInput, match="stall_ratio: must be < 1"):
        MotionSettings(stall_ratio=1.0)
    with pytest.raises(InvalidInput, match="goal_fade: must be >= 0"):
        MotionSettings(goal_fade=-0.1)
    with pytest.raises(TaskFileError, match="point 1: expected 3 numbers") as info:
        motion_settings_from_spec({"via": [[0.1, 0.2, 0.3], [0.1]]}, source="t.toml")
    assert info.value.field == "motion.via"
