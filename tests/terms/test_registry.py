"""Defining term classes: registration by kind, the errors of a wrong definition."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import posture
from posture.costs import CostTerm
from posture.exceptions import SolverError, TaskFileError, TermDefinitionError
from posture.goals import Goal
from posture.humans import Kinematics
from posture.terms import cost_kinds, goal_kinds, is_builtin
from posture.terms.registry import _TABLES


@pytest.fixture
def forget():  # noqa: ANN201
    """Drop the kinds a test defines from the registry afterwards."""
    before = {family: dict(table) for family, table in _TABLES.items()}
    yield
    for family, table in _TABLES.items():
        for kind in [k for k, cls in table.items() if not is_builtin(cls)]:
            del table[kind]
        table.update({k: c for k, c in before[family].items() if not is_builtin(c)})


def test_a_cost_without_its_gradient_is_refused_when_defined(forget) -> None:
    with pytest.raises(TermDefinitionError, match=r"NoGradient: a cost kind must define gradient"):

        @dataclass(frozen=True, kw_only=True, eq=False)
        class NoGradient(CostTerm):
            kind = "no_gradient"

            def value(self, kin: Kinematics) -> float:
                return 0.0

    assert "no_gradient" not in cost_kinds()


def test_a_goal_without_residual_and_jacobian_is_refused(forget) -> None:
    with pytest.raises(
        TermDefinitionError, match=r"Bare: a goal kind must define residual, jacobian"
    ):

        @dataclass(frozen=True, kw_only=True, eq=False)
        class Bare(Goal):
            kind = "bare"

            def errors(self, kin: Kinematics) -> dict[str, float]:
                return {"position": 0.0}


def test_a_builtin_kind_cannot_be_taken(forget) -> None:
    with pytest.raises(TermDefinitionError, match="'discomfort' is already taken by posture"):

        class Mine(CostTerm):
            kind = "discomfort"

            def value(self, kin: Kinematics) -> float:
                return 0.0

            def gradient(self, kin: Kinematics) -> np.ndarray:
                return np.zeros(kin.q.size)

    assert cost_kinds()["discomfort"] is posture.costs.DiscomfortCost


def test_a_kind_must_be_a_name(forget) -> None:
    with pytest.raises(TermDefinitionError, match="kind must be a name"):

        class Spaced(CostTerm):
            kind = "my cost"


def _elbow_cost() -> type:
    @dataclass(frozen=True, kw_only=True, eq=False)
    class ElbowFlexion(CostTerm):
        """(q_elbow - 1)^2 on the right elbow (a test term)."""

        kind = "test_elbow"
        joint: str = "right_elbow_Z"

        def _index(self, kin: Kinematics) -> int:
            return kin.human.joint_index(self.joint)

        def value(self, kin: Kinematics) -> float:
            return float((kin.q[self._index(kin)] - 1.0) ** 2)

        def gradient(self, kin: Kinematics) -> np.ndarray:
            g = np.zeros(kin.q.size)
            i = self._index(kin)
            g[i] = 2.0 * (kin.q[i] - 1.0)
            return g

    return ElbowFlexion


def test_a_user_cost_is_a_task_file_kind(forget) -> None:
    cls = _elbow_cost()
    assert cost_kinds()["test_elbow"] is cls
    task = posture.Task.from_dict(
        {
            "goals": [{"kind": "position", "frame": "right_grip", "target": [0.4, -0.2, 0.3]}],
            "costs": [{"kind": "discomfort"}, {"kind": "test_elbow", "weight": 5.0}],
        }
    )
    assert isinstance(task.costs[1], cls) and task.costs[1].weight == 5.0
    result = posture.solve(task)
    plain = posture.solve(task.replace(costs=task.costs[:1]))
    elbow = task.human.joint_index("right_elbow_Z")
    assert abs(result.q[elbow] - 1.0) < abs(plain.q[elbow] - 1.0)
    with pytest.raises(TaskFileError, match=r"costs\.1\.jont: unknown option"):
        posture.Task.from_dict(
            {"costs": [{"kind": "discomfort"}, {"kind": "test_elbow", "jont": 1}]}
        )


def test_a_user_cost_without_casadi_form_names_what_ipopt_needs(forget) -> None:
    pytest.importorskip("casadi")
    cls = _elbow_cost()
    task = posture.Task.from_dict(
        {"goals": [{"kind": "position", "frame": "right_grip", "target": [0.4, -0.2, 0.3]}]}
    )
    task = task.replace(costs=(cls(),))
    with pytest.raises(SolverError, match=r"test_elbow.*ElbowFlexion.*define symbolic_value"):
        posture.solve(task, method="ipopt")


def test_redefining_a_user_class_replaces_it(forget) -> None:
    first = _elbow_cost()
    second = _elbow_cost()
    assert first is not second and cost_kinds()["test_elbow"] is second


def test_goal_kinds_are_the_task_file_kinds() -> None:
    with pytest.raises(TaskFileError, match=r"goals\.0\.kind: 'positon' is not a goal kind"):
        posture.Task.from_dict({"goals": [{"kind": "positon", "frame": "right_grip"}]})
    assert set(goal_kinds(task_files=True)) >= {"position", "pose", "direction"}
    # The obstacle potential is a cost term the task builds itself, not a task-file kind.
    assert posture.obstacles.ObstaclePotential.kind == "obstacle"
    assert "obstacle" in cost_kinds() and "obstacle" not in cost_kinds(task_files=True)
    with pytest.raises(TaskFileError, match=r"costs\.0\.kind: 'obstacle' is not a cost kind"):
        posture.Task.from_dict({"costs": [{"kind": "obstacle"}]})
