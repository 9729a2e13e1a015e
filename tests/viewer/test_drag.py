"""Drag coalescing: the solver thread takes the latest pose of each goal."""

from __future__ import annotations

import numpy as np


def test_dragging_coalesces_to_the_latest_pose(full_app):
    app = full_app
    app.reset()
    path = [np.array([0.45, -0.2 + 0.01 * k, 0.3 + 0.005 * k]) for k in range(15)]
    for k, point in enumerate(path):
        app.request_goal_pose(0, point, np.eye(3), final=k == len(path) - 1)
    assert app.wait_idle(timeout=20.0)
    np.testing.assert_allclose(app.task.goals[0].target, path[-1])
    np.testing.assert_allclose(app.human.frame_position(app.q, "right_grip"), path[-1], atol=1e-4)
    assert app.evaluation.reached
    assert f"{app.evaluation.terms['discomfort']:.4g}" in app.panel_text()["costs"]
