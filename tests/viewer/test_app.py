"""Server-side tests of the viewer: scene, steering through the server API, panels, errors."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

import posture
from posture.costs import DiscomfortCost
from posture.exceptions import InvalidInput
from posture.goals import (
    DirectionGoal,
    LineGoal,
    OrientationGoal,
    PlaneGoal,
    PoseGoal,
    PositionGoal,
    RegionGoal,
)
from posture.task import Task
from posture.viewer.app import NEAR_LIMIT, PortInUse, ViewerApp, check_bind, joint_rows
from posture.viewer.commands import build_viewer
from posture.viewer.motion_view import MotionView, interpolate, load_trajectory
from posture.viewer.scene import (
    CapsuleHumanVisual,
    MeshHumanVisual,
    envelope_mesh,
    goal_from_gizmo,
    goal_gizmo,
    rotation_from_wxyz,
    rotation_with_z,
    wxyz_from_rotation,
)
from posture.viewer.study_view import colour_ramp, load_study_data, rank_fraction
from tests.viewer import make_study, make_trajectory

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def full_app():
    app = ViewerApp(Task.from_toml("reach_right_hand"), port=0)
    yield app
    app.stop()


@pytest.fixture(scope="module")
def iowa_app():
    app = ViewerApp(Task.from_toml("mi2004_point01"), port=0)
    yield app
    app.stop()


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    return make_study(tmp_path_factory.mktemp("study"))


@pytest.fixture(scope="module")
def trajectory_file(tmp_path_factory):
    return make_trajectory(tmp_path_factory.mktemp("motion"))


def _listening_address(port: int) -> set[str]:
    """Local addresses of the sockets listening on ``port``, from /proc/net/tcp{,6}."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        with open(table) as stream:
            next(stream)
            for line in stream:
                fields = line.split()
                address, state = fields[1], fields[3]
                host, hex_port = address.rsplit(":", 1)
                if int(hex_port, 16) == port and state == "0A":  # 0A: LISTEN
                    found.add(host)
    return found


# Scene ------------------------------------------------------------------------------------


def test_full_body_is_drawn_with_its_meshes_in_the_world_frame(full_app):
    app = full_app
    assert isinstance(app.visual, MeshHumanVisual)
    geometry = app.visual.geometry
    assert app.visual.node_count == geometry.ngeoms == 23
    human, q = app.human, app.q
    handles = dict(
        zip([o.name for o in geometry.geometryObjects], app.visual._handles, strict=True)
    )
    # The hand mesh sits on the hand joint: its node is where posture's FK puts the link.
    hand = human.frame_position(q, "right_hand")
    np.testing.assert_allclose(handles["right_hand_0"].position, hand, atol=1e-9)
    np.testing.assert_allclose(
        rotation_from_wxyz(handles["right_hand_0"].wxyz),
        human.frame_rotation(q, "right_hand"),
        atol=1e-9,
    )
    # The pelvis mesh hangs on the universe: posture's root rotation turns URDF y (up) to z.
    pelvis = rotation_from_wxyz(handles["middle_pelvis_0"].wxyz)
    np.testing.assert_allclose(pelvis @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-9)
    # Standing on the floor about a leg's length below the pelvis.
    assert -1.15 < app.visual.lowest_point() < -0.8


def test_iowa15_is_drawn_as_capsules_between_joint_centres(iowa_app):
    app = iowa_app
    visual = app.visual
    assert isinstance(visual, CapsuleHumanVisual)
    human, q = app.human, app.q
    data = human.model.createData()
    pin.framesForwardKinematics(human.model, data, q)
    lengths = []
    for handle, (a, b) in zip(visual._cylinders, visual.segments, strict=True):
        start, end = a.position(data), b.position(data)
        length = float(np.linalg.norm(end - start))
        lengths.append(length)
        np.testing.assert_allclose(handle.position, start, atol=1e-12)
        if length > 1e-4:
            assert handle.scale[2] == pytest.approx(length)
            axis = rotation_from_wxyz(handle.wxyz)[:, 2]
            np.testing.assert_allclose(start + length * axis, end, atol=1e-9)
        else:
            assert not handle.visible
    # The arm ends at the fingertip the task's goal is on.
    tip = human.frame_position(q, "right_fingertip")
    ends = [b.position(data) for _, b in visual.segments]
    assert min(np.linalg.norm(e - tip) for e in ends) < 1e-12
    assert sum(lengths) > 0.8  # spine, shoulder, upper arm, forearm, hand


@pytest.mark.parametrize(
    "goal",
    [
        PositionGoal(frame="right_grip", target=[0.4, -0.2, 0.3]),
        DirectionGoal(frame="gaze", target=[0.6, 0.0, 0.3]),
        RegionGoal(
            frame="right_grip", shape="box", center=[0.4, -0.2, 0.2], half_extents=[0.05] * 3
        ),
        OrientationGoal(frame="right_grip", target=rotation_with_z([1.0, 0.0, 0.2])),
        PoseGoal(frame="right_grip", target=[0.4, -0.2, 0.3], rotation=np.eye(3)),
        LineGoal(frame="right_grip", point=[0.4, -0.2, 0.3], direction=[0.0, 0.0, 1.0]),
        PlaneGoal(frame="right_grip", point=[0.4, 0.0, 0.0], normal=[1.0, 0.0, 0.0]),
    ],
    ids=lambda g: g.kind,
)
def test_goal_controls_round_trip(goal):
    """A control at the goal's own pose gives the goal back; moving it moves the goal."""
    here = np.array([0.1, -0.2, 0.3])
    gizmo = goal_gizmo(goal, here)
    same = goal_from_gizmo(goal, gizmo.position, gizmo.rotation)
    assert goal_gizmo(same, here).position == pytest.approx(gizmo.position)
    np.testing.assert_allclose(goal_gizmo(same, here).rotation, gizmo.rotation, atol=1e-12)
    shift = np.array([0.05, -0.02, 0.01])
    turn = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)
    moved = goal_from_gizmo(goal, gizmo.position + shift, turn @ gizmo.rotation)
    after = goal_gizmo(moved, here)
    if gizmo.translate:
        np.testing.assert_allclose(after.position, gizmo.position + shift, atol=1e-12)
    if gizmo.rotate:
        if goal.kind in ("line", "plane"):  # only the z axis (direction, normal) matters
            np.testing.assert_allclose(after.rotation[:, 2], (turn @ gizmo.rotation)[:, 2])
        else:
            np.testing.assert_allclose(after.rotation, turn @ gizmo.rotation, atol=1e-9)
    assert gizmo.translate or gizmo.rotate


def test_every_goal_kind_is_drawn_and_solved():
    human = posture.load_human("full_body")
    goals = (
        PositionGoal(frame="right_grip", target=[0.4, -0.25, 0.25], hard=True),
        DirectionGoal(frame="gaze", target=[0.8, 0.0, 0.4], hard=True, tolerance=0.02),
        RegionGoal(
            frame="left_grip", shape="sphere", center=[0.2, 0.25, 0.0], radius=0.05, hard=True
        ),
        PlaneGoal(frame="left_fingertip", point=[0.0, 0.0, -0.1], normal=[0, 0, 1.0], hard=True),
    )
    task = Task(human=human, goals=goals, costs=(DiscomfortCost(),), name="all kinds")
    with ViewerApp(task, port=0) as app:
        assert len(app.goal_visuals) == 4
        assert app.evaluation.reached
        text = app.panel_text()["goals"]
        for goal in goals:
            assert goal.label in text
        # The direction goal's ray starts at the eyes and points along the line of sight.
        # (viser keeps points as float32: about 1e-7 relative.)
        ray = app.goal_visuals[1].ray.points[0].astype(float)
        np.testing.assert_allclose(ray[0], human.frame_position(app.q, "gaze"), atol=1e-6)
        sight = human.frame_rotation(app.q, "gaze")[:, 0]
        direction = (ray[1] - ray[0]) / np.linalg.norm(ray[1] - ray[0])
        np.testing.assert_allclose(direction, sight, atol=1e-6)


def test_orientation_pose_and_line_goals_are_steered_by_rotation():
    human = posture.load_human("full_body")
    turn = pin.rpy.rpyToMatrix(0.0, 0.3, 0.0)
    goals = (
        PoseGoal(frame="right_grip", target=[0.4, -0.25, 0.25], rotation=np.eye(3)),
        OrientationGoal(frame="left_grip", target=np.eye(3)),
        LineGoal(frame="gaze", point=[0.5, 0.0, 0.5], direction=[1.0, 0.0, 0.0]),
    )
    task = Task(human=human, goals=goals, costs=(DiscomfortCost(weight=1e-3),), name="turns")
    with ViewerApp(task, port=0) as app:
        assert [v.goal.kind for v in app.goal_visuals] == ["pose", "orientation", "line"]
        errors = app.evaluation.goal_errors
        # The orientation control sits on the left hand and turns the goal's axes.
        hand = app.human.frame_position(app.q, "left_grip")
        np.testing.assert_allclose(app.goal_visuals[1].control.position, hand, atol=1e-9)
        app.move_goal(1, position=[9.0, 9.0, 9.0], rotation=turn)
        np.testing.assert_allclose(app.task.goals[1].target, turn, atol=1e-12)
        hand = app.human.frame_position(app.q, "left_grip")
        np.testing.assert_allclose(app.goal_visuals[1].control.position, hand, atol=1e-9)
        # A line is turned about its point: its direction is the control's z axis.
        app.move_goal(2, position=[0.6, 0.0, 0.5], rotation=rotation_with_z([1.0, 0.0, -0.2]))
        line = app.task.goals[2]
        np.testing.assert_allclose(line.point, [0.6, 0.0, 0.5])
        np.testing.assert_allclose(line.direction, np.array([1.0, 0.0, -0.2]) / np.hypot(1, 0.2))
        drawn = app.goal_visuals[2].shapes[0].points[0]
        np.testing.assert_allclose(
            np.cross(drawn[1] - drawn[0], line.direction), 0.0, atol=1e-6
        )  # float32
        assert len(errors) == 3 and app.evaluation.goal_errors[1] < 0.05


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


def test_quaternion_conversion_is_viser_wxyz():
    r = pin.rpy.rpyToMatrix(0.3, -0.4, 1.2)
    wxyz = wxyz_from_rotation(r)
    x, y, z, w = pin.Quaternion(r).coeffs()
    np.testing.assert_allclose(wxyz, [w, x, y, z])
    np.testing.assert_allclose(rotation_from_wxyz(wxyz), r, atol=1e-12)
    np.testing.assert_allclose(rotation_with_z([0.0, 1.0, 1.0])[:, 2], [0, 2**-0.5, 2**-0.5])


def test_envelope_mesh_lies_on_the_n_ellipsoid():
    axes, exps = np.array([0.3, 0.2, 0.1]), np.array([8.0, 8.0, 8.0])
    vertices, faces = envelope_mesh(axes, exps)
    value = np.sum(np.abs(vertices / axes) ** exps, axis=1)
    np.testing.assert_allclose(value, 1.0, atol=1e-6)
    assert faces.shape[1] == 3


# Steering ---------------------------------------------------------------------------------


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
    assert app._weight_sliders[0].value == 3.0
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
    body = posture.anthropometry.preset("female_p5")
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


def test_joint_table_highlights_joints_near_a_limit(full_app):
    app = full_app
    app.reset()
    human = app.human
    j = human.joint_index("right_elbow_Z")
    q = app.q.copy()
    span = human.upper[j] - human.lower[j]
    q[j] = human.upper[j] - 0.5 * NEAR_LIMIT * span
    app.show_posture(q, note="test")
    rows = {r.name: r for r in joint_rows(human, q, app.task.active)}
    assert rows["right_elbow_Z"].near_limit

    def elbow_row() -> str:
        html = app.panel_text()["joints"]
        return next(r for r in html.split("<tr") if "<td>right_elbow_Z" in r)

    assert "background:#ffd5cc" in elbow_row()
    q[j] = human.lower[j] + 0.5 * span
    app.show_posture(q, note="test")
    assert "background:#ffd5cc" not in elbow_row()
    # Exactly at 5 % it is near; just beyond it is not.
    q[j] = human.upper[j] - NEAR_LIMIT * span
    assert {r.name: r for r in joint_rows(human, q)}["right_elbow_Z"].near_limit
    q[j] = human.upper[j] - 1.01 * NEAR_LIMIT * span
    assert not {r.name: r for r in joint_rows(human, q)}["right_elbow_Z"].near_limit
    assert app.result is None and "test" in app.panel_text()["status"]
    app.reset()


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


# Binding and errors -----------------------------------------------------------------------


@pytest.mark.skipif(not os.path.exists("/proc/net/tcp"), reason="reads Linux's /proc/net/tcp")
def test_binds_loopback_only(full_app):
    assert full_app.url == f"http://127.0.0.1:{full_app.port}"
    assert _listening_address(full_app.port) == {"0100007F"}  # 127.0.0.1, nothing else


def test_port_in_use_is_refused():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(PortInUse, match=f"port {port} .* in use"):
            check_bind("127.0.0.1", port)
        with pytest.raises(PortInUse):
            build_viewer("reach_right_hand", port=port)
    with pytest.raises(InvalidInput, match="--port"):
        check_bind("127.0.0.1", 70000)
    with pytest.raises(InvalidInput, match="--host"):
        check_bind("203.0.113.7", 0)  # TEST-NET-3: not an address of this machine


def test_missing_inputs_are_one_line_errors(tmp_path):
    with pytest.raises(InvalidInput, match="--study: results file .*nope.sqlite' does not exist"):
        build_viewer("reach_right_hand", port=0, study=str(tmp_path / "nope.sqlite"))
    with pytest.raises(InvalidInput, match="--motion: trajectory file"):
        build_viewer(port=0, motion=str(tmp_path / "nope.json"))
    with pytest.raises(InvalidInput, match="give a TASK"):
        build_viewer(port=0)
    (tmp_path / "junk.sqlite").write_text("not a database")
    with pytest.raises(InvalidInput, match="--study"):
        load_study_data(tmp_path / "junk.sqlite")


def _run_module(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "posture.viewer", *args],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )


def test_module_exits_2_with_one_line_on_bad_input(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        busy = _run_module("reach_right_hand", "--port", str(port))
    assert busy.returncode == 2
    assert busy.stderr.strip().count("\n") == 0 and f"port {port}" in busy.stderr
    missing = _run_module("reach_right_hand", "--study", str(tmp_path / "nope.sqlite"))
    assert missing.returncode == 2
    assert missing.stderr.startswith("error: --study") and missing.stderr.count("\n") == 1


def test_module_serves_until_interrupted():
    proc = subprocess.Popen(
        [sys.executable, "-m", "posture.viewer", "reach_right_hand", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    try:
        line = proc.stdout.readline()
        assert line.startswith("posture viewer: http://127.0.0.1:"), line
        port = int(line.split("http://127.0.0.1:")[1].split()[0])
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            pass
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
    assert "viewer stopped" in out


# Study and motion ---------------------------------------------------------------------------


def test_study_view_draws_colours_and_selects(study_file):
    app = build_viewer(port=0, study=str(study_file))
    try:
        view = app.study
        rows = load_study_data(study_file).rows
        assert len(rows) == 24 and len(view.data.groups) == 2
        assert view.group == ("female_p5", "projection")  # groups in sorted order
        assert len(view.reached_rows) + len(view.unreached_rows) == 12
        assert len(view.unreached_rows) >= 1 and view.unreached.visible
        reached_xyz = np.array([[r["x"], r["y"], r["z"]] for r in view.reached_rows])
        np.testing.assert_allclose(view.points.batched_positions, reached_xyz, atol=1e-6)
        assert view.column == "discomfort"
        # Comfort zone: the threshold splits the reached targets; those above are grey.
        values = view.values()
        view.set_threshold(float(np.median(values)))
        zone = view.comfortable()
        np.testing.assert_array_equal(zone, values <= np.median(values))
        colours = view.colours()
        assert np.all(colours[~zone] == 175)
        low, high = int(np.argmin(values)), int(np.argmax(values[zone] if zone.any() else values))
        assert colours[low][0] < colours[np.flatnonzero(zone)[high]][0]  # redder when worse
        assert f"{int(zone.sum())} targets" in view.summary.content
        # Clicking a target shows its stored posture, with the swept goal on the target.
        row = view.reached_rows[2]
        event = SimpleNamespace(instance_index=2, ray_origin=(0, 0, 0), ray_direction=(1, 0, 0))
        assert view._pick(view.reached_rows, event) is row
        origin = np.array([row["x"], row["y"], row["z"]]) + [2.0, 0.0, 0.0]
        by_ray = SimpleNamespace(instance_index=None, ray_origin=origin, ray_direction=(-1, 0, 0))
        assert view._pick(view.reached_rows, by_ray) is row
        view.select(row["idx"])
        np.testing.assert_allclose(app.q, row["q"])
        np.testing.assert_allclose(app.task.goals[0].target, [row["x"], row["y"], row["z"]])
        assert app.evaluation.reached
        assert f"study target {row['idx']}" in app.panel_text()["status"]
        miss = view.unreached_rows[0]
        view.select(miss["idx"])
        assert not app.evaluation.reached and "not reached" in view.info.content
        with pytest.raises(InvalidInput, match="not in"):
            view.select(999)
        # Each row is shown on its own body: the other group rebuilds the human.
        view.set_group("male_p50 / projection")
        row = view.reached_rows[0]
        view.select(row["idx"])
        assert app.human.body == posture.anthropometry.preset("male_p50")
        assert isinstance(app.visual, MeshHumanVisual)
        np.testing.assert_allclose(
            app.human.frame_position(app.q, "right_grip"), [row["x"], row["y"], row["z"]], atol=2e-4
        )
        with pytest.raises(InvalidInput, match="valid"):
            view.set_group("nobody / projection")
    finally:
        app.stop()


def test_switching_models_redraws_the_human(full_app):
    app = full_app
    app.reset()
    app.set_human("iowa15")
    assert isinstance(app.visual, CapsuleHumanVisual) and app.q.size == 15
    assert app.evaluation.reached  # iowa15 has a right_grip frame too
    assert "iowa15" in app.panel_text()["status"]
    app.reset()
    assert isinstance(app.visual, MeshHumanVisual) and app.q.size == 36


def test_colour_ramp_and_ranks():
    ramp = colour_ramp(np.array([0.0, 0.5, 1.0]), 0.0, 1.0)
    np.testing.assert_array_equal(ramp, [[40, 170, 80], [240, 200, 40], [220, 50, 40]])
    np.testing.assert_allclose(rank_fraction(np.array([5.0, 1.0, 100.0])), [0.5, 0.0, 1.0])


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
