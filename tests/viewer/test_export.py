"""The posture export (JSON)."""

from __future__ import annotations

import json

import pytest

from posture.task import Task


def test_export_is_json_of_the_shown_posture(full_app):
    app = full_app
    app.reset()
    app.set_goal_target(0, [0.5, -0.15, 0.3])
    payload = json.loads(json.dumps(app.export()))
    assert payload["q"] == pytest.approx(app.q.tolist())
    assert payload["joint_names"] == list(app.human.joint_names)
    assert payload["goal_specs"][0]["target"] == pytest.approx([0.5, -0.15, 0.3])
    assert payload["reached"] is True and payload["solver"]["status"] == app.result.status
    assert payload["rula"]["grand_score"] == app.scores["rula"]["grand_score"]
    again = Task.from_toml("reach_right_hand").with_goal_target(0, [0.5, -0.15, 0.3])
    assert again.evaluate(payload["q"]).reached
    app.reset()
