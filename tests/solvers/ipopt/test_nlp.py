"""The task as an NLP (posture.solvers.ipopt.nlp): the IPOPT plugin, the reaching guess."""

from __future__ import annotations

import numpy as np
import pytest

from posture.exceptions import InvalidInput
from posture.humans import Human

ca = pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

from posture.solvers.ipopt import (  # noqa: E402
    solve_ipopt,
    task_nlp,
)
from tests.solvers.ipopt.common import (  # noqa: E402
    _reach,
)


def test_ipopt_plugin_loads() -> None:
    x = ca.SX.sym("x")
    solver = ca.nlpsol(
        "s",
        "ipopt",
        {"x": x, "f": (x - 2) ** 2},
        {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"},
    )
    assert float(solver(x0=0)["x"]) == pytest.approx(2.0)


def test_initial_guess_reaches_and_is_an_option(full_body: Human, targets) -> None:
    task = _reach(full_body, targets[1])
    nlp = task_nlp(task)
    p = nlp.parameters(task, task.initial)
    x = nlp.guess(task.initial[nlp.active], p)
    lo, hi = nlp.bounds()
    assert np.all(x >= lo) and np.all(x <= hi)
    assert task.evaluate(nlp.full(x, task.initial)).goal_errors[0] < 1e-6
    with_guess = solve_ipopt(task, task.initial)
    without = solve_ipopt(task, task.initial, initial_guess=False)
    assert with_guess.reached and without.reached
    with pytest.raises(InvalidInput, match="initial_guess"):
        solve_ipopt(task, task.initial, initial_guess="yes")
