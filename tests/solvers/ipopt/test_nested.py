"""Mi et al.'s DOT-DOT (posture.solvers.ipopt.nested)."""

from __future__ import annotations

import pytest

from posture import (
    Task,
)

ca = pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

from posture.solvers.ipopt import (  # noqa: E402
    solve_ipopt,
)
from tests.solvers.ipopt.common import (  # noqa: E402
    _assert_clear,
)


@pytest.mark.parametrize("name", ["reach_past_shelf_edge", "reach_into_box"])
def test_nested_with_hard_obstacles_converges(name: str) -> None:
    # The outer problem's clearance rows of y*(z) take a limited-memory Hessian; with the
    # exact Hessian of the objective alone reach_into_box ran into the iteration limits.
    # IPOPT converges on the outer problem, but y*(z) reaches the target exactly: within
    # the tolerance ball the objective still falls (about 1e-3 relative), so the posture
    # is no first-order point of the task: ``stalled``, its residual well above tolerance.
    task = Task.from_toml(name)
    result = solve_ipopt(task, task.initial, strategy="nested")
    assert all(r["status"] == "Solve_Succeeded" for r in result.info["runs"][0]["phases"])
    assert result.status == "stalled" and result.optimality > 1e-3, result.info["runs"]
    _assert_clear(task, result)
    constrained = solve_ipopt(task, task.initial)
    assert result.objective == pytest.approx(constrained.objective, rel=1e-2)
