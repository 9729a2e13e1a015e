"""Obstacles in the scene and their clearance lines."""

from __future__ import annotations

import numpy as np

from posture.task import Task
from posture.viewer.app import ViewerApp


def test_obstacles_are_drawn_with_clearance_lines():
    task = Task.from_toml("reach_past_shelf_edge")
    with ViewerApp(task, port=0) as app:
        visual = app.obstacle_visual
        parts = sum(len(o.primitives) for o in task.obstacles)
        assert visual is not None and len(visual._parts) == parts
        obstacle, primitive, handle = visual._parts[0]
        placement = obstacle.pose.at(0.0) * primitive.pose.at(0.0)
        np.testing.assert_allclose(handle.position, placement.translation)
        # The hard clearances are listed with the goals.
        for name in app.evaluation.clearances:
            assert name in app.panel_text()["goals"]
