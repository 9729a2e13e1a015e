"""``posture motion``: the trajectory it writes."""

from __future__ import annotations

import numpy as np
import pytest

from posture.cli import main


def test_motion_writes_a_trajectory(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    from posture.motion import Trajectory

    out = tmp_path / "traj.json"
    assert main(["motion", "reach_right_hand", "--out", str(out)]) == 0
    assert "reached" in capsys.readouterr().out
    trajectory = Trajectory.from_json(out)
    assert trajectory.reached and trajectory.limits_held()
    assert trajectory.final_error < 2e-3
    assert np.all(np.diff(trajectory.times) > 0.0)
