"""Typed solver options: strict types, full field paths in the messages."""

from __future__ import annotations

import dataclasses

import pytest

from posture import Task, solve
from posture.exceptions import InvalidInput
from posture.solvers.projection import ProjectionOptions
from posture.solvers.scipy import ScipyOptions
from posture.task import STRATEGIES


def test_defaults_and_frozen() -> None:
    options = ProjectionOptions()
    assert (options.strategy, options.max_iterations, options.starts) == ("local", 500, 4)
    assert (options.seed, options.gtol, options.metric) == (0, 1e-7, "newton")
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.starts = 2  # type: ignore[misc]
    assert ProjectionOptions.from_mapping({"gtol": 1, "metric": "bfgs"}).gtol == 1.0


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"strategy": "genetic"}, r"solver\.strategy: 'genetic' is not one of local, multistart"),
        ({"metric": "dfp"}, r"solver\.metric: 'dfp' is not one of newton, bfgs"),
        ({"max_iterations": True}, r"solver\.max_iterations: True is not an integer"),
        ({"starts": "4"}, r"solver\.starts: '4' is not an integer"),
        ({"starts": 2.0}, r"solver\.starts: 2\.0 is not an integer"),
        ({"starts": 0}, r"solver\.starts: 0 is below the minimum 1"),
        ({"gtol": "1e-7"}, r"solver\.gtol: '1e-7' is not a number"),
        ({"gtol": False}, r"solver\.gtol: False is not a number"),
        ({"gtol": -1.0}, r"solver\.gtol: -1\.0 is not a finite number > 0"),
        ({"tolerance": 1.0}, r"solver: unknown tolerance; valid: gtol, max_iterations"),
    ],
)
def test_bad_values_name_the_field(values: dict, match: str) -> None:
    with pytest.raises(InvalidInput, match=match):
        ProjectionOptions.from_mapping(values, field="solver")


def test_strategy_names_come_from_the_task_module() -> None:
    assert dataclasses.fields(ProjectionOptions)[0].metadata["choices"] == STRATEGIES["projection"]


def test_solve_builds_typed_options() -> None:
    task = Task.from_toml("reach_right_hand")
    with pytest.raises(InvalidInput, match=r"options\.metric: 'lbfgs' is not one of"):
        solve(task, method="projection", metric="lbfgs")
    with pytest.raises(InvalidInput, match=r"options: unknown metric"):
        solve(task, method="slsqp", metric="bfgs")
    with pytest.raises(InvalidInput, match=r"options\.seed: -1 is below the minimum 0"):
        solve(task, method="slsqp", seed=-1)
    assert ScipyOptions.from_mapping({"starts": 1}).starts == 1
