"""The operational-space reach motion with obstacle avoidance (Khatib 1986)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import posture
from posture.exceptions import InvalidInput
from posture.humans import example_robot_data_file, load_human
from posture.motion import (
    MotionSettings,
    Trajectory,
    simulate_reach,
    simulate_task,
    simulate_task_file,
)
from posture.obstacles import (
    Box,
    FunctionPose,
    LinearMotionPose,
    Obstacle,
    Sphere,
    chain_links,
    human_links,
)
from tests.motion import ARM, ARM_LINKS, GOAL, V_MAX, catalogue_motion, free_clearance


def test_free_reach_is_straight_and_speed_limited(full_body, free):
    assert free.reached, free.message
    assert free.final_error <= MotionSettings().goal_tolerance
    # Eqs. 13-15: the speed saturates at V_max and never exceeds it (integration aside).
    assert 0.95 * V_MAX < free.max_speed <= 1.001 * V_MAX
    # Outside the regions of influence (no joint nears a limit here) the path is a line.
    assert free.path_deviation() < 1e-3
    assert free.limits_held()
    assert free.check() == []
    # The hand hangs at the start: the path rises 0.5 m.
    assert np.linalg.norm(free.end_effector[0] - GOAL) > 0.45
    # Locked joints do not move.
    locked = [i for i, name in enumerate(full_body.joint_names) if name not in ARM]
    assert np.all(free.q[:, locked] == free.q[0, locked])


#: Goals in front of the body for reaches from the hanging arm (the hand starts by the thigh).
FRONT_GOALS = {"chest height": [0.45, -0.25, 0.35], "waist height": [0.4, -0.2, 0.1]}


@pytest.mark.parametrize("joints", [ARM, None], ids=["arm", "whole chain"])
@pytest.mark.parametrize("goal", FRONT_GOALS.values(), ids=FRONT_GOALS.keys())
def test_reach_from_the_hanging_arm_keeps_the_speed_limit(full_body, goal, joints):
    """From full_body's neutral posture a wrist nears its limit on the way (eqs. 27-29).

    Its joint-limit force must not push the hand past V_max, and the decoupling over each
    servo period keeps the integration from adding to the speed (docs/design/motion.md).
    """
    neutral = full_body.neutral
    assert full_body.frame_position(neutral, "right_grip")[2] < -0.3  # the arm hangs
    motion = simulate_reach(full_body, "right_grip", goal, joints=joints)
    assert motion.reached, motion.message
    assert 0.95 * V_MAX < motion.max_speed <= 1.001 * V_MAX
    assert motion.limits_held()
    assert motion.check() == []
    # A barrier acted: some moving joint came within rho_0 of a limit ...
    idx = [full_body.joint_index(j) for j in motion.active_joints]
    lower, upper = full_body.lower[idx], full_body.upper[idx]
    gap = np.minimum(motion.q[:, idx] - lower, upper - motion.q[:, idx]).min()
    assert 0.0 < gap < 0.5 * MotionSettings().joint_rho_0
    # ... through the self-motion: the hand kept (nearly) its straight line.
    assert motion.path_deviation() < 4e-3


def test_direct_joint_limits_also_keep_the_speed_but_bend_the_path(full_body):
    """Eq. 30 as the paper writes it: each joint's own limit force, added to the torque."""
    goal = FRONT_GOALS["chest height"]
    direct = simulate_reach(
        full_body, "right_grip", goal, joints=ARM, settings=MotionSettings(joint_limits="direct")
    )
    assert direct.reached and direct.limits_held()
    assert direct.max_speed <= 1.001 * V_MAX
    through_null = simulate_reach(full_body, "right_grip", goal, joints=ARM)
    assert direct.path_deviation() > 2.0 * through_null.path_deviation()


def test_a_joint_the_reach_drives_into_its_limit_holds(full_body):
    """Without the wrist, a goal near the shoulder needs more elbow flexion than it has.

    The self-motion cannot help (the elbow angle is set by the hand's distance to the
    shoulder): the elbow's limit force acts directly, the hand stops short, and the run
    reports a local minimum, within the speed limit.
    """
    motion = simulate_reach(full_body, "right_grip", [0.1, -0.2, 0.25], joints=ARM[:4])
    assert motion.status == "local_minimum", motion.message
    assert motion.final_error > 0.05
    assert motion.limits_held()
    elbow = full_body.joint_index("right_elbow_Z")
    assert full_body.upper[elbow] - motion.q[:, elbow].max() < MotionSettings().joint_rho_0
    assert motion.max_speed <= 1.001 * V_MAX


def test_joint_limit_forces_hold_the_limits(full_body, start):
    """Started with the forearm turned out, a wrist joint nears its limit: eqs. 27-29 hold it."""
    turned = start.copy()
    turned[full_body.joint_index("right_elbow_Y")] = 0.0
    idx = [full_body.joint_index(j) for j in ARM]

    def gap(motion):
        lower, upper = full_body.lower[idx], full_body.upper[idx]
        return np.minimum(motion.q[:, idx] - lower, upper - motion.q[:, idx]).min()

    motion = simulate_reach(full_body, "right_grip", GOAL, q0=turned, joints=ARM)
    assert gap(motion) < MotionSettings().joint_rho_0  # a barrier acted ...
    assert gap(motion) > 0.0 and motion.limits_held()  # ... and held
    assert motion.reached
    weak = MotionSettings(joint_eta=1e-9)
    unprotected = simulate_reach(
        full_body, "right_grip", GOAL, q0=turned, joints=ARM, settings=weak
    )
    assert gap(unprotected) < gap(motion)  # without the barrier the joint goes nearer


def test_at_rest_on_the_goal_the_torques_hold_gravity(full_body, free):
    idx = [full_body.joint_index(j) for j in free.active_joints]
    data = full_body.model.createData()
    gravity = pin.computeGeneralizedGravity(full_body.model, data, free.q[-1])[idx]
    assert np.linalg.norm(free.torques[-1] - gravity) < 0.02 * np.linalg.norm(gravity)
    assert np.linalg.norm(free.torques[0] - gravity) > 0.1  # it had to accelerate


def test_obstacle_in_the_straight_path_is_avoided(full_body, start, free):
    ball = Obstacle(primitives=(Sphere(radius=0.04, pose=[0.44, -0.27, 0.10]),), rho_0=0.08)
    links = human_links(full_body, ARM_LINKS)
    assert free_clearance(full_body, free, ball, links) < -0.02  # the free path goes through
    motion = simulate_reach(full_body, "right_grip", GOAL, q0=start, joints=ARM, obstacles=[ball])
    assert motion.reached, motion.message
    assert min(motion.min_clearance().values()) > 0.01
    assert motion.limits_held()
    assert motion.max_speed <= 1.001 * V_MAX
    assert motion.path_deviation() > 0.03  # it went around


def test_protected_forearm_keeps_clear_of_a_post(full_body, start, free):
    """Only the upper arm and forearm are protected, from a post beside the free forearm path.

    Directly (eq. 30) the hand is pushed off its line; through the null space the rest of
    the arm makes way and the hand keeps (nearly) its straight line.
    """
    q = free.q[int(0.55 * len(free.q))]
    forearm = 0.5 * (
        full_body.frame_position(q, "right_elbow") + full_body.frame_position(q, "right_wrist")
    )
    post = Obstacle(
        primitives=(Sphere(radius=0.025, pose=forearm + [0.05, -0.05, 0.0]),),
        name="post",
        rho_0=0.06,
        links=("right_upper_arm", "right_forearm"),
    )
    assert free_clearance(full_body, free, post, human_links(full_body, ARM_LINKS[:2])) < -0.01
    deviation = {}
    for settings in (MotionSettings(), MotionSettings(avoidance="null_space", null_damping=20.0)):
        motion = simulate_reach(
            full_body, "right_grip", GOAL, q0=start, joints=ARM, obstacles=[post], settings=settings
        )
        assert motion.reached, motion.message
        assert motion.min_clearance()["post"] > 0.01
        assert motion.limits_held()
        deviation[settings.avoidance] = motion.path_deviation()
    assert deviation["direct"] > 0.02
    assert deviation["null_space"] < min(0.01, 0.25 * deviation["direct"])


def crossing_ball(speed: float, start_y: float) -> Obstacle:
    """A ball moving along +y across the arm's free path, in the hand's way at about 1 s."""
    return Obstacle(
        primitives=(Sphere(radius=0.04),),
        pose=LinearMotionPose(position=[0.44, start_y, 0.05], velocity=[0.0, speed, 0.0]),
        name="ball",
        rho_0=0.08,
    )


FREE = MotionSettings(obstacle_speed="free")


@pytest.mark.parametrize(
    ("speed", "start_y", "free_excess"),
    [(0.15, -0.45, 1.03), (0.3, -0.6, 1.5)],
    ids=["0.15 m/s", "0.3 m/s (V_max)"],
)
def test_moving_obstacle_is_avoided_within_v_max(
    full_body, start, free, speed, start_y, free_excess
):
    """A ball crossing the path pushes the hand aside (eqs. 18, 25) at no more than V_max.

    With ``obstacle_speed = "free"`` (eq. 30 as written) the same FIRAS forces push the hand
    past V_max; the default routes their end-effector share through eq. 15's limit.
    """
    ball = crossing_ball(speed, start_y)
    links = human_links(full_body, ARM_LINKS)
    assert free_clearance(full_body, free, ball, links) < -0.02  # the free path is hit
    limited = simulate_reach(full_body, "right_grip", GOAL, q0=start, joints=ARM, obstacles=[ball])
    assert limited.settings.obstacle_speed == "limited"
    assert limited.reached, limited.message
    assert limited.max_speed <= 1.001 * V_MAX
    # Every protected link (the clearance is the nearest of them) stays off the ball.
    assert limited.min_clearance()["ball"] > 0.0
    assert limited.clearance.min() < ball.rho_0  # the ball's field acted
    assert limited.limits_held()
    assert limited.check(speed_tolerance=0.001) == []
    unlimited = simulate_reach(
        full_body, "right_grip", GOAL, q0=start, joints=ARM, obstacles=[ball], settings=FREE
    )
    assert unlimited.reached and unlimited.min_clearance()["ball"] > 0.0
    assert unlimited.max_speed > free_excess * V_MAX  # the obstacle pushed the hand faster


def test_limited_obstacle_speed_is_eq_30_while_the_push_stays_under_v_max(full_body, start, free):
    """The post beside the forearm repels it without pushing the hand's desired speed past
    V_max: the limit never clips, and both settings give the same motion (eq. 30 exactly).
    """
    q = free.q[int(0.55 * len(free.q))]
    forearm = 0.5 * (
        full_body.frame_position(q, "right_elbow") + full_body.frame_position(q, "right_wrist")
    )
    post = Obstacle(
        primitives=(Sphere(radius=0.025, pose=forearm + [0.05, -0.05, 0.0]),),
        name="post",
        rho_0=0.06,
        links=("right_upper_arm", "right_forearm"),
    )
    run = {
        mode: simulate_reach(
            full_body,
            "right_grip",
            GOAL,
            q0=start,
            joints=ARM,
            obstacles=[post],
            settings=MotionSettings(obstacle_speed=mode),
        )
        for mode in ("limited", "free")
    }
    assert np.count_nonzero(run["limited"].clearance < post.rho_0) > 100  # the field acted
    assert run["limited"].reached and run["limited"].path_deviation() > 0.02  # and moved it
    assert run["limited"].q.shape == run["free"].q.shape
    assert np.allclose(run["limited"].q, run["free"].q, rtol=0.0, atol=1e-9)


def test_obstacle_faster_than_v_max_is_a_reported_collision(full_body, start):
    """A ball crossing at 2 V_max: the hand, limited to V_max, cannot outrun it.

    The run stops at the first contact and says why; with ``"free"`` the FIRAS forces throw
    the hand clear at more than twice V_max.
    """
    ball = crossing_ball(0.6, -0.9)
    settings = MotionSettings()
    caught = simulate_reach(full_body, "right_grip", GOAL, q0=start, joints=ARM, obstacles=[ball])
    assert caught.status == "collision", caught.message
    assert "link 'right_hand' touched obstacle 'ball'" in caught.message
    assert "faster than V_max" in caught.message and "obstacle_speed = 'free'" in caught.message
    # Stopped at the contact: clear until the last sample, which touches.
    clearance = caught.clearance[:, 0]
    assert clearance[-1] <= 0.0 and np.all(clearance[:-1] > 0.0)
    assert caught.duration < 0.2 * settings.duration
    assert caught.max_speed <= 1.001 * V_MAX and caught.limits_held()
    assert any("touched obstacle 'ball'" in p for p in caught.check())
    assert not caught.reached
    thrown = simulate_reach(
        full_body, "right_grip", GOAL, q0=start, joints=ARM, obstacles=[ball], settings=FREE
    )
    assert thrown.reached, thrown.message
    assert thrown.min_clearance()["ball"] > 0.0 and thrown.limits_held()
    assert thrown.max_speed > 2.0 * V_MAX


def test_weak_potential_is_a_reported_collision(full_body, start):
    """A static ball in the path with a FIRAS gain too weak to hold the hand off."""
    ball = Obstacle(primitives=(Sphere(radius=0.04, pose=[0.44, -0.27, 0.10]),), rho_0=0.08)
    motion = simulate_reach(
        full_body,
        "right_grip",
        GOAL,
        q0=start,
        joints=ARM,
        obstacles=[ball],
        settings=MotionSettings(eta=1e-7),
    )
    assert motion.status == "collision"
    assert "the FIRAS forces did not keep it clear; raise eta or rho_0" in motion.message
    assert motion.clearance[-1, 0] <= 0.0 < motion.clearance[:-1, 0].min()


def test_local_minimum_is_reported(full_body, start):
    wall = Obstacle(
        primitives=(Box(half_extents=[0.15, 0.15, 0.01], pose=[0.42, -0.28, 0.12]),),
        name="wall",
        rho_0=0.08,
    )
    settings = MotionSettings(duration=8.0)
    motion = simulate_reach(
        full_body, "right_grip", GOAL, q0=start, joints=ARM, obstacles=[wall], settings=settings
    )
    assert motion.status == "local_minimum"
    assert "local minimum" in motion.message
    assert motion.duration < 0.6 * settings.duration  # it stopped, it did not loop
    assert motion.final_error > 0.1
    assert motion.min_clearance()["wall"] > 0.0
    assert any("goal not reached" in p for p in motion.check())


def test_robot_arm(tmp_path):
    """A UR5 (example-robot-data): a straight reach, then one around a ball."""
    robot = load_human(example_robot_data_file("ur_description/urdf/ur5_joint_limited_robot.urdf"))
    q0 = robot.posture([0.0, -1.2, 1.6, -1.97, -1.57, 0.0])
    start_point = robot.frame_position(q0, "tool0")
    goal = start_point + np.array([0.0, 0.5, -0.05])
    frames = ["shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint"]
    links = chain_links(
        robot,
        [*frames, "wrist_3_joint", "tool0"],
        [0.06, 0.05, 0.045, 0.045, 0.04],
        names=["upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3"],
    )
    free = simulate_reach(robot, "tool0", goal, q0=q0, links=links)
    assert free.reached and free.path_deviation() < 1e-3
    assert free.max_speed <= 1.001 * V_MAX and free.limits_held()
    down = simulate_reach(robot, "tool0", start_point + [-0.3, 0.0, -0.2], q0=q0)
    assert down.reached and down.path_deviation() < 1e-3
    assert 0.95 * V_MAX < down.max_speed <= 1.001 * V_MAX and down.limits_held()
    # 0.93 m from the shoulder, beyond the UR5's reach: the arm straightens and stalls
    # (Lambda is damped at the singularity) instead of diverging.
    beyond = simulate_reach(robot, "tool0", start_point + [0.2, 0.3, 0.2], q0=q0)
    assert beyond.status == "local_minimum", beyond.message
    assert beyond.max_speed <= 1.001 * V_MAX and beyond.limits_held()
    centre = start_point + 0.3 * (goal - start_point) + np.array([0.04, 0.0, 0.0])
    ball = Obstacle(primitives=(Sphere(radius=0.03, pose=centre),), name="ball", rho_0=0.05)
    assert free_clearance(robot, free, ball, links) < 0.0
    motion = simulate_reach(robot, "tool0", goal, q0=q0, links=links, obstacles=[ball])
    assert motion.reached, motion.message
    assert motion.min_clearance()["ball"] > 0.01 and motion.limits_held()
    assert motion.max_speed <= 1.001 * V_MAX
    Trajectory.from_json(motion.to_json(tmp_path / "ur5.json"))
    with pytest.raises(posture.HumanModelError, match="no anthropometric body"):
        simulate_reach(robot, "tool0", goal, q0=q0, obstacles=[ball])


def test_interrupted_run_keeps_what_was_computed(full_body, start):
    def placement(t: float) -> pin.SE3:
        if t > 0.3:
            raise KeyboardInterrupt
        return pin.SE3(np.eye(3), np.array([2.0, 0.0, 0.0]))

    far = Obstacle(primitives=(Sphere(radius=0.1),), pose=FunctionPose(function=placement))
    motion = simulate_reach(full_body, "right_grip", GOAL, q0=start, joints=ARM, obstacles=[far])
    assert motion.status == "interrupted"
    assert 0.25 < motion.duration <= 0.3 and len(motion.times) == len(motion.q) > 60
    assert motion.obstacles[0]["note"] == "pose given as a function"


def test_input_errors(full_body, start):
    with pytest.raises(InvalidInput, match="goal: expected 3 numbers"):
        simulate_reach(full_body, "right_grip", [0.1, 0.2], q0=start, joints=ARM)
    with pytest.raises(InvalidInput, match="none of the moving joints moves frame"):
        simulate_reach(full_body, "right_grip", GOAL, q0=start, joints=["left_knee_Z"])
    bad = full_body.neutral.copy()
    bad[full_body.joint_index("right_elbow_Z")] = -0.5
    with pytest.raises(InvalidInput, match="q0: the start posture violates joint limits"):
        simulate_reach(full_body, "right_grip", GOAL, q0=bad, joints=ARM)
    hand = full_body.frame_position(start, "right_grip")
    inside = Obstacle(primitives=(Sphere(radius=0.05, pose=hand),), name="jar")
    with pytest.raises(InvalidInput, match="q0: link 'right_.*' starts inside obstacle 'jar'"):
        simulate_reach(full_body, "right_grip", GOAL, q0=start, joints=ARM, obstacles=[inside])


def test_via_points_make_a_polyline(full_body, start):
    """The servo drives the hand to each intermediate goal in turn, in straight lines."""
    via = (0.25, -0.45, 0.05)
    settings = MotionSettings(via=[via])
    motion = simulate_reach(full_body, "right_grip", GOAL, q0=start, joints=ARM, settings=settings)
    assert motion.reached, motion.message
    assert settings.via == (via,)
    # It passed by the intermediate goal, which is off the straight line by 20 cm ...
    passed = np.linalg.norm(motion.end_effector - np.array(via), axis=1).min()
    assert passed <= settings.via_tolerance
    straight = simulate_reach(full_body, "right_grip", GOAL, q0=start, joints=ARM)
    assert np.linalg.norm(straight.end_effector - np.array(via), axis=1).min() > 0.15
    # ... along the polyline start -> via -> goal, cutting the corner within the tolerance.
    assert motion.path_deviation() < settings.via_tolerance
    assert motion.max_speed <= 1.001 * V_MAX and motion.limits_held()
    again = Trajectory.from_json(motion.to_json())
    assert again.settings == motion.settings and again.path_deviation() == motion.path_deviation()


def plate_beyond_the_goal() -> Obstacle:
    """A plate 11 cm in front of GOAL: the goal is inside its region of influence for the hand."""
    return Obstacle(
        primitives=(Box(half_extents=[0.01, 0.15, 0.15], pose=[0.56, -0.25, 0.35]),),
        name="plate",
        rho_0=0.08,
    )


def test_goal_inside_a_region_of_influence_needs_the_goal_fade(full_body, start):
    """Khatib's field has its minimum short of such a goal; the fade makes it the minimum."""
    plate = plate_beyond_the_goal()
    held = simulate_reach(full_body, "right_grip", GOAL, q0=start, joints=ARM, obstacles=[plate])
    assert held.status == "local_minimum", held.message
    assert held.final_error > 0.02 and held.duration < 4.0
    assert "held back by obstacle 'plate' (link 'right_hand'" in held.message
    assert "goal_fade" in held.message
    faded = simulate_reach(
        full_body,
        "right_grip",
        GOAL,
        q0=start,
        joints=ARM,
        obstacles=[plate],
        settings=MotionSettings(goal_fade=0.2),
    )
    assert faded.reached, faded.message
    assert faded.min_clearance()["plate"] > 0.005  # the hand tilted away, through the null space
    assert faded.max_speed <= 1.001 * V_MAX and faded.limits_held()


def test_speed_limit_holds_under_a_violent_self_motion():
    """Null-space avoidance under the table throws the joints about (5-10 rad/s).

    The servo step is recomputed where its predicted end posture misses.
    """
    _, motion = simulate_task_file(
        "reach_under_table", settings=MotionSettings(avoidance="null_space")
    )
    assert motion.reached, motion.message
    idx = [motion.joint_names.index(j) for j in motion.active_joints]
    assert np.abs(motion.velocity[:, idx]).max() > 4.0  # the violent self-motion is there
    assert motion.max_speed <= 1.001 * V_MAX
    assert motion.limits_held() and motion.min_clearance()["table_top"] > 0.0


def test_barrier_damping_keeps_the_wrist_from_ringing():
    """Into the box, the undamped barriers ring the light wrist between the walls and limits."""
    task, damped = catalogue_motion("reach_into_box")
    assert damped.settings.barrier_damping > 0.0
    ringing = simulate_task(task, settings=replace(damped.settings, barrier_damping=0.0))
    idx = [damped.joint_names.index(j) for j in damped.active_joints]
    assert ringing.reached and ringing.limits_held()
    assert np.abs(damped.velocity[:, idx]).max() < 4.0
    assert np.abs(ringing.velocity[:, idx]).max() > 5.0
