"""The app's server API: steering, weights, methods, humans, errors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import posture
from posture.exceptions import InvalidInput
from posture.humans.anthropometry import preset
from posture.task import Task
from posture.viewer.human_visual import CapsuleHumanVisual, MeshHumanVisual
from posture.viewer.rotations import rotation_from_wxyz


def test_moving_a_goal_resolves_warm_and_updates_the_panels(full_app):
    app = full_app
    app.reset()
    before_q, before = app.q.copy(), app.panel_text()
    start_task = app.task
    target = np.array([0.50, -0.12, 0.38])
    ev = app.set_goal_target(0, target)
    assert ev.reached
    np.testing.assert_allclose(app.human.frame_position(app.q, "right_grip"), target, atol=1e-4)
    assert np.abs(app.q - before_q).max() > 0.05
    # The warm start is the posture shown before the move.
    expected = posture.solve(start_task.with_goal_target(0, target), q0=before_q)
    np.testing.assert_allclose(app.q, expected.q, atol=1e-12)
    # Panels follow: the new discomfort, the status, the target sphere and its control.
    after = app.panel_text()
    discomfort = app.evaluation.terms["discomfort"]
    assert f"{discomfort:.4g}" in after["costs"] and after["costs"] != before["costs"]
    assert "reached" in after["status"]
    # Every mesh is where the geometry model puts it (the ones that did not move included).
    mesh = app.visual
    data = pin.GeometryData(mesh.geometry)
    pin.updateGeometryPlacements(
        app.human.model, app.human.model.createData(), mesh.geometry, data, app.q
    )
    for handle, placement in zip(mesh._handles, data.oMg, strict=True):
        np.testing.assert_allclose(handle.position, placement.translation, atol=1e-9)
        np.testing.assert_allclose(rotation_from_wxyz(handle.wxyz), placement.rotation, atol=1e-9)
    visual = app.goal_visuals[0]
    np.testing.assert_allclose(visual.shapes[0].position, target)
    np.testing.assert_allclose(visual.control.position, target)
    assert visual.shapes[0].color == (40, 170, 80)


def test_an_unreachable_target_is_reported_not_raised(full_app):
    app = full_app
    ev = app.set_goal_target(0, [1.6, -0.2, 0.3])
    assert not ev.reached
    text = app.panel_text()
    assert "**no**" in text["goals"] and "not reached" in text["status"]
    assert app.goal_visuals[0].shapes[0].color == (220, 60, 40)
    app.reset()
    assert app.evaluation.reached


def test_weights_method_and_errors(full_app):
    app = full_app
    app.reset()
    app.set_cost_weight(0, 3.0)
    assert app.task.costs[0].weight == 3.0
    assert app.controls.weight_sliders[0].value == 3.0
    assert "| discomfort |" in app.panel_text()["costs"] and "| 3 |" in app.panel_text()["costs"]
    assert app.evaluation.cost == pytest.approx(3.0 * app.evaluation.terms["discomfort"])
    app.set_method("slsqp")
    assert app.result.method == "slsqp" and "slsqp" in app.panel_text()["status"]
    with pytest.raises(InvalidInput, match="projection"):
        app.set_method("newton")
    with pytest.raises(InvalidInput, match="out of range"):
        app.set_goal_target(5, [0.0, 0.0, 0.0])
    with pytest.raises(InvalidInput, match=">= 0"):
        app.set_cost_weight(0, -1.0)
    app.reset()
    assert app.method == "projection" and app.task.costs[0].weight == 1.0


def test_anthropometry_rescales_the_meshes(full_app):
    app = full_app
    app.reset()
    tall_floor = app.visual.lowest_point()
    app.set_human("full_body", preset="female_p5")
    body = preset("female_p5")
    assert app.human.body.stature == pytest.approx(body.stature)
    assert "female" in app.panel_text()["status"]
    assert app.evaluation.reached
    handle = app.visual._handles[
        [o.name for o in app.visual.geometry.geometryObjects].index("right_hand_0")
    ]
    np.testing.assert_allclose(
        handle.position, app.human.frame_position(app.q, "right_hand"), atol=1e-9
    )
    # A shorter body: the floor is nearer the pelvis.
    assert app.visual.lowest_point() > tall_floor + 0.1
    with pytest.raises(posture.PostureError):
        app.set_human("full_body", stature=9.0)
    assert app.human.body.stature == pytest.approx(body.stature)  # the previous one stays
    app.reset()
    assert app.human.body.stature == pytest.approx(
        Task.from_toml("reach_right_hand").human.body.stature
    )


def test_iowa15_panels_and_steering(iowa_app):
    app = iowa_app
    text = app.panel_text()
    assert "iowa15" in text["status"] and "discomfort" in text["costs"]
    assert "q10" in text["joints"]
    target = np.array(app.task.goals[0].target) + [0.0, 0.03, 0.03]
    assert app.set_goal_target(0, target).reached
    np.testing.assert_allclose(
        app.human.frame_position(app.q, "right_fingertip"), target, atol=1e-4
    )


def test_switching_models_redraws_the_human(full_app):
    app = full_app
    app.reset()
    app.set_human("iowa15")
    assert isinstance(app.visual, CapsuleHumanVisual) and app.q.size == 15
    assert app.evaluation.reached  # iowa15 has a right_grip frame too
    assert "iowa15" in app.panel_text()["status"]
    app.reset()
    assert isinstance(app.visual, MeshHumanVisual) and app.q.size == 36
