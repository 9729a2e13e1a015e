"""Typed options of method "ipopt" (posture.solvers.ipopt.options)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from posture import solve
from posture.exceptions import InvalidInput
from posture.task import STRATEGIES as TASK_STRATEGIES

ca = pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

from posture.solvers.ipopt import (  # noqa: E402
    DEFAULT_OPTIONS,
    STRATEGIES,
    IpoptOptions,
    solve_ipopt,
)
from tests.solvers.ipopt.common import (  # noqa: E402
    _reach,
)


def test_options_are_validated(full_body, targets) -> None:
    task = _reach(full_body, targets[0])
    with pytest.raises(InvalidInput, match="strategy.*constrained"):
        solve_ipopt(task, task.initial, strategy="fastest")
    with pytest.raises(InvalidInput, match="valid:.*distance_weight"):
        solve_ipopt(task, task.initial, gtol=1e-3)
    with pytest.raises(InvalidInput, match="hessian"):
        solve_ipopt(task, task.initial, hessian="bfgs")


def test_defaults_and_names_are_those_of_the_solver() -> None:
    options = IpoptOptions()
    assert options.strategy == "constrained" and options.max_iterations == 500
    assert STRATEGIES == TASK_STRATEGIES["ipopt"]
    assert set(DEFAULT_OPTIONS) == {
        "strategy",
        "max_iterations",
        "starts",
        "seed",
        "tolerance",
        "distance_weight",
        "hessian",
        "compile",
        "linear_solver",
        "time_limit",
        "initial_guess",
        "print_level",
        "ipopt_options",
        "warm_start",
    }
    assert IpoptOptions.from_mapping({}) == options
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.tolerance = 1e-3  # type: ignore[misc]


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("tol", 1e-8, r"^options\.tol: unknown option .*valid: .*tolerance"),
        ("strategy", "fastest", r"^options\.strategy: 'fastest' is not one of constrained"),
        ("tolerance", True, r"^options\.tolerance: expected a finite number > 0, got True$"),
        ("tolerance", "1e-8", r"^options\.tolerance: expected a finite number > 0, got '1e-8'"),
        ("tolerance", -1.0, r"^options\.tolerance: .*got -1\.0$"),
        ("distance_weight", float("nan"), r"^options\.distance_weight: "),
        ("max_iterations", 2.0, r"^options\.max_iterations: expected an integer >= 1, got 2\.0"),
        ("max_iterations", False, r"^options\.max_iterations: expected an integer >= 1"),
        ("starts", 0, r"^options\.starts: expected an integer >= 1, got 0$"),
        ("seed", "1", r"^options\.seed: expected an integer >= 0"),
        ("print_level", 13, r"^options\.print_level: expected an integer from 0 to 12"),
        ("hessian", "bfgs", r"^options\.hessian: 'bfgs' is not one of exact, limited-memory$"),
        ("compile", "yes", r"^options\.compile: expected true, false or 'auto', got 'yes'$"),
        ("initial_guess", 1, r"^options\.initial_guess: expected true or false, got 1$"),
        ("linear_solver", 3, r"^options\.linear_solver: "),
        ("ipopt_options", [1], r"^options\.ipopt_options: expected a table of IPOPT options"),
        ("warm_start", {"x": [0.0]}, r"^options\.warm_start: expected a Result of method"),
    ],
)
def test_a_bad_option_names_its_field_value_and_valid_choices(name, value, message) -> None:
    with pytest.raises(InvalidInput, match=message) as caught:
        IpoptOptions.from_mapping({name: value})
    assert "\n" not in str(caught.value)
    if name != "tol":
        with pytest.raises(InvalidInput, match=message.replace("options", "solver", 1)):
            IpoptOptions.from_mapping({name: value}, field="solver")


def test_values_are_typed_and_normalised() -> None:
    options = IpoptOptions.from_mapping(
        {"max_iterations": np.int64(30), "tolerance": 1, "ipopt_options": {"mu_init": 0.1}}
    )
    assert options.max_iterations == 30 and type(options.max_iterations) is int
    assert options.tolerance == 1.0 and type(options.tolerance) is float
    assert dict(options.ipopt_options) == {"mu_init": 0.1}
    with pytest.raises(TypeError):
        options.ipopt_options["mu_init"] = 1.0  # type: ignore[index]
    assert IpoptOptions(compile="auto").compile in (True, False)
    assert options.replace(strategy="weighted").strategy == "weighted"
    with pytest.raises(InvalidInput, match=r"^options\.strategy"):
        IpoptOptions(strategy="fastest")


def test_options_object_or_keywords_solve_alike(full_body, targets) -> None:
    task = _reach(full_body, targets[0])
    by_name = solve_ipopt(task, task.initial, strategy="weighted", tolerance=1e-8)
    given = IpoptOptions(strategy="weighted", tolerance=1e-8)
    by_object = solve_ipopt(task, task.initial, options=given)
    np.testing.assert_array_equal(by_object.q, by_name.q)
    assert by_object.iterations == by_name.iterations
    mixed = solve_ipopt(
        task, task.initial, options=IpoptOptions(strategy="weighted"), tolerance=1e-8
    )
    np.testing.assert_array_equal(mixed.q, by_name.q)
    with pytest.raises(InvalidInput, match="options: expected an IpoptOptions"):
        solve_ipopt(task, task.initial, options={"strategy": "weighted"})
    # posture.solve passes its options by name.
    np.testing.assert_array_equal(
        solve(task, method="ipopt", strategy="weighted", tolerance=1e-8).q, by_name.q
    )
