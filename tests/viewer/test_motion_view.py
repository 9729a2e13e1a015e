"""The motion view: scrubbing and playback."""

from __future__ import annotations

import time

import numpy as np
import pytest

from posture.exceptions import InvalidInput
from posture.task import Task
from posture.viewer.app import ViewerApp
from posture.viewer.commands import build_viewer
from posture.viewer.motion_view import MotionView, interpolate, load_trajectory


def test_motion_view_scrubs_and_plays(trajectory_file):
    trajectory = load_trajectory(trajectory_file)
    times, qs = trajectory.times, trajectory.q
    mid = 0.5 * (times[10] + times[11])
    np.testing.assert_allclose(interpolate(times, qs, mid), 0.5 * (qs[10] + qs[11]))
    np.testing.assert_allclose(interpolate(times, qs, times[5]), qs[5])
    app = build_viewer("reach_right_hand", port=0, motion=str(trajectory_file))
    try:
        view = app.motion
        assert app.result is None  # a motion is shown, not solved
        np.testing.assert_allclose(app.q, qs[0])
        view.show(times[40])
        np.testing.assert_allclose(app.q, qs[40])
        assert view._time.value == pytest.approx(times[40])
        assert f"{times[40]:.3f} s" in view.info.content
        view.play()
        time.sleep(0.6)
        view.pause()
        assert not view.playing and view.t > times[40] + 0.2
        np.testing.assert_allclose(app.q, view.posture_at(view.t), atol=1e-12)
        view.show(times[-1] + 5.0)  # clamped to the end: the goal is reached
        np.testing.assert_allclose(
            app.human.frame_position(app.q, trajectory.frame), trajectory.goal, atol=5e-3
        )
    finally:
        app.stop()
    with ViewerApp(Task.from_toml("mi2004_point01"), port=0) as other:
        with pytest.raises(InvalidInput, match="not for the task's human"):
            MotionView(other, trajectory)
