"""The trajectory's JSON round trip."""

from __future__ import annotations

import numpy as np
import pytest

from posture.exceptions import InvalidInput
from posture.motion import Trajectory


def test_json_round_trip(free, tmp_path):
    path = tmp_path / "traj.json"
    text = free.to_json(path)
    again = Trajectory.from_json(path)
    assert Trajectory.from_json(text).status == again.status == "reached"
    for name in ("times", "q", "velocity", "torques", "end_effector", "speed", "clearance"):
        assert np.array_equal(getattr(again, name), getattr(free, name))
    assert again.settings == free.settings
    assert again.joint_names == free.joint_names and again.active_joints == free.active_joints
    assert again.limits_held() and again.check() == []
    with pytest.raises(InvalidInput, match="not a posture motion trajectory"):
        Trajectory.from_json('{"times": []}')
