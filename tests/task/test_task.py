"""Task files and task assembly."""

from __future__ import annotations

import numpy as np
import pytest

from posture import PositionGoal, Task
from posture.costs import DiscomfortCost
from posture.exceptions import InvalidInput, TaskFileError
from posture.humans import Human
from posture.task import LinearConstraint, catalogue_tasks
from tests.conftest import random_postures
from tests.utils import finite_difference

BASE = {
    "human": "full_body",
    "goals": [{"kind": "position", "frame": "right_grip", "target": [0.4, -0.2, 0.2]}],
    "costs": [{"kind": "discomfort"}],
}


@pytest.mark.parametrize("name", sorted(catalogue_tasks()))
def test_catalogue_tasks_load(name: str) -> None:
    task = Task.from_toml(catalogue_tasks()[name])
    assert task.goals and task.name == name
    assert Task.from_toml(name).name == name  # by catalogue name too


def test_from_dict_matches_from_toml(tmp_path) -> None:
    path = tmp_path / "t.toml"
    path.write_text(
        'human = "full_body"\n[[goals]]\nkind = "position"\nframe = "right_grip"\n'
        'target = [0.4, -0.2, 0.2]\n[[costs]]\nkind = "discomfort"\n'
    )
    a, b = Task.from_toml(path), Task.from_dict(BASE)
    q = a.human.neutral + 0.01
    assert a.objective(q)[0] == pytest.approx(b.objective(q)[0], rel=1e-14)


def _bad(**changes: object) -> dict:
    spec = {**BASE, **changes}
    return spec


@pytest.mark.parametrize(
    ("spec", "field", "text"),
    [
        (
            _bad(goals=[{"kind": "position", "frame": "right_hnd", "target": [0, 0, 0]}]),
            "goals.0.frame",
            "right_hand",
        ),
        (
            _bad(
                goals=[
                    {
                        "kind": "position",
                        "frame": "right_grip",
                        "target": [0, float("nan"), 0],
                    }
                ]
            ),
            "goals.0.target",
            "not finite",
        ),
        (
            _bad(
                goals=[
                    {
                        "kind": "position",
                        "frame": "right_grip",
                        "target": [0, float("inf"), 0],
                    }
                ]
            ),
            "goals.0.target",
            "not finite",
        ),
        (
            _bad(
                goals=[
                    {
                        "kind": "position",
                        "frame": "right_grip",
                        "target": [0, 0, 0],
                        "weight": -1,
                    }
                ]
            ),
            "goals.0.weight",
            "greater than or equal to 0",
        ),
        (
            _bad(goals=[{"kind": "positon", "frame": "right_grip", "target": [0, 0, 0]}]),
            "goals.0.kind",
            "'position'",
        ),
        (
            _bad(
                goals=[
                    {
                        "kind": "position",
                        "frame": "right_grip",
                        "target": [0, 0, 0],
                        "colour": "red",
                    }
                ]
            ),
            "goals.0.colour",
            "valid fields",
        ),
        (
            _bad(goals=[{"kind": "position", "frame": "right_grip"}]),
            "goals.0.target",
            "needs",
        ),
        (_bad(initial=[0.0] * 35), "initial", "expected 36 values"),
        (_bad(initial={"right_elbw_Z": 0.1}), "initial", "right_elbow_Z"),
        (_bad(human="robot"), "human", "full_body"),
        (
            _bad(costs=[{"kind": "discomfort", "weights": {"nope": 1.0}}]),
            "costs.0",
            "nope",
        ),
        (_bad(costs=[{"kind": "comfort"}]), "costs.0.kind", "'discomfort'"),
        (_bad(costs=[{"kind": "discomfort", "weight": -2.0}]), "costs.0.weight", "0"),
        (_bad(solver={"method": "newton"}), "solver.method", "'slsqp'"),
        (_bad(joints={"frozen": ["nope"]}), "joints.frozen", "nope"),
        (
            _bad(
                goals=[
                    {
                        "kind": "position",
                        "frame": "right_grip",
                        "target": [0, 0, 0],
                        "root": "left_shoulder_Z",
                    }
                ]
            ),
            "goals.0.root",
            "does not move",
        ),
        (_bad(colour="red"), "colour", "unknown field"),
    ],
)
def test_bad_task_names_the_field(spec: dict, field: str, text: str) -> None:
    with pytest.raises(TaskFileError) as info:
        Task.from_dict(spec, source="bad.toml")
    assert info.value.field == field
    message = str(info.value)
    assert message.startswith(f"bad.toml: {field}: ")
    assert text in message


def test_malformed_toml(tmp_path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("human = \n[[goals]\n")
    with pytest.raises(TaskFileError, match="malformed TOML"):
        Task.from_toml(path)
    with pytest.raises(TaskFileError, match="does not exist"):
        Task.from_toml(tmp_path / "missing.toml")


def test_active_joints_are_union_of_chains(full_body: Human) -> None:
    goals = (
        PositionGoal(frame="right_grip", target=[0.4, -0.2, 0.2], root="right_shoulder_Z"),
        PositionGoal(frame="left_elbow", target=[0.1, 0.3, 0.1], root="left_shoulder_Z"),
    )
    task = Task(human=full_body, goals=goals)
    names = {full_body.joint_names[i] for i in task.active}
    assert "middle_lumbar_Z" not in names
    assert {"right_shoulder_Z", "right_wrist_X", "left_shoulder_Y"} <= names
    assert "left_elbow_Z" not in names  # the left chain ends at the elbow frame
    frozen = Task(human=full_body, goals=goals, frozen_joints=("right_elbow_Z",))
    assert full_body.joint_index("right_elbow_Z") not in frozen.active


def test_objective_gradient_matches_finite_differences(full_body: Human) -> None:
    task = Task.from_dict(
        {
            **BASE,
            "goals": [
                {"kind": "position", "frame": "right_grip", "target": [0.4, -0.2, 0.2]},
                {
                    "kind": "direction",
                    "frame": "gaze",
                    "target": [0.6, 0.1, 0.2],
                    "weight": 0.5,
                },
            ],
            "costs": [{"kind": "discomfort"}, {"kind": "effort", "weight": 0.3}],
        }
    )
    for q in random_postures(full_body, 3, seed=11):
        _, grad = task.objective(q)
        fd = finite_difference(lambda x: task.objective(x)[0], q)
        np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-7)


def test_hard_constraint_jacobian(full_body: Human) -> None:
    spec = {**BASE, "goals": [{**BASE["goals"][0], "hard": True, "tolerance": 0.01}]}
    task = Task.from_dict(spec)
    q = random_postures(full_body, 1, seed=5)[0]
    _, jac = task.hard_constraints(q)
    fd = finite_difference(lambda x: task.hard_constraints(x)[0], q)
    np.testing.assert_allclose(jac, fd, rtol=1e-5, atol=1e-6)


def test_evaluate_reports_terms_and_errors(full_body: Human) -> None:
    task = Task.from_dict(BASE)
    ev = task.evaluate(full_body.neutral)
    assert ev.terms == {"discomfort": 0.0}
    grip = full_body.frame_position(full_body.neutral, "right_grip")
    assert ev.goal_errors[0] == pytest.approx(np.linalg.norm(grip - [0.4, -0.2, 0.2]))
    assert not ev.reached and ev.limits_held


def test_linear_constraints_and_initial_limits(full_body: Human) -> None:
    con = LinearConstraint({"middle_lumbar_Z": 1.0, "middle_thoracic_Z": -1.0}, 0.0)
    task = Task(human=full_body, goals=(), costs=(DiscomfortCost(),), constraints=(con,))
    a_eq, b_eq, a_in, _ = task.linear
    assert a_eq.shape == (1, 36) and a_in.shape == (0, 36) and b_eq[0] == 0.0
    with pytest.raises(InvalidInput, match="violates joint limits"):
        Task(human=full_body, initial={"right_elbow_Z": -1.0})


def test_solver_strategy_is_checked_against_the_method() -> None:
    ok = Task.from_dict({**BASE, "solver": {"method": "ipopt", "strategy": "weighted"}})
    assert ok.method == "ipopt" and ok.options["strategy"] == "weighted"
    with pytest.raises(TaskFileError) as info:
        Task.from_dict({**BASE, "solver": {"method": "projection", "strategy": "weighted"}})
    assert info.value.field == "solver.strategy" and "multistart" in str(info.value)


def test_with_goal_target_changes_only_that_target(full_body) -> None:
    goals = (
        PositionGoal(frame="right_grip", target=[0.4, -0.2, 0.2], hard=True),
        PositionGoal(frame="left_grip", target=[0.3, 0.3, 0.0], weight=2.0),
    )
    task = Task(human=full_body, goals=goals, costs=(DiscomfortCost(),))
    moved = task.with_goal_target(1, [0.5, 0.1, 0.3])
    np.testing.assert_array_equal(moved.goals[1].target, [0.5, 0.1, 0.3])
    np.testing.assert_array_equal(task.goals[1].target, [0.3, 0.3, 0.0])  # original intact
    assert moved.goals[0] is task.goals[0] and moved.goals[1].weight == 2.0
    np.testing.assert_array_equal(moved.active, task.active)
    assert moved.hard_goals == (task.goals[0],)
    # The copy evaluates like a task built from scratch with that target.
    fresh = task.replace(goals=(goals[0], goals[1].replace(target=np.array([0.5, 0.1, 0.3]))))
    q = full_body.neutral
    assert moved.evaluate(q).objective == pytest.approx(fresh.evaluate(q).objective, rel=1e-12)
    with pytest.raises(InvalidInput, match="target"):
        task.with_goal_target(0, [0.1, float("nan"), 0.0])


def test_without_obstacles_shares_costs_and_drops_potential_and_clearance() -> None:
    base = {
        "human": "full_body",
        "goals": [{"kind": "position", "frame": "right_grip", "target": [0.4, -0.2, 0.1]}],
        "costs": [{"kind": "discomfort"}],
        "obstacles": [
            {"name": "wall", "primitive": "box", "size": [0.1, 1.0, 1.0],
             "pose": {"position": [2.0, 0.0, 0.0]}, "hard": True},
            {"name": "ball", "primitive": "sphere", "size": 0.05,
             "pose": {"position": [2.0, 1.0, 0.0]}, "hard": False},
        ],
    }  # fmt: skip
    task = Task.from_dict(base)
    assert task.clearance is not None and len(task.bound_costs) == 2
    free = task.without_obstacles()
    assert free.obstacles == () and free.clearance is None
    assert len(free.bound_costs) == 1 and free.bound_costs[0] is task.bound_costs[0]
    # Copies for other targets share the same relaxed cost tuple (cached structures).
    twin = task.with_goal_target(0, [0.5, -0.2, 0.1])
    assert twin.without_obstacles().bound_costs is free.bound_costs
    assert task.obstacles_clear(task.initial)
    near = Task.from_dict(
        {**base, "obstacles": [{**base["obstacles"][1], "pose": {"position": [0.0, -0.2, -0.3]},
                                "size": 0.2}]}
    )  # fmt: skip
    assert not near.obstacles_clear(near.initial)
    assert Task.from_dict({**base, "obstacles": []}).without_obstacles().obstacles == ()
