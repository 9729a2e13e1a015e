"""The iterate monitor (posture.solvers.ipopt.monitor) stops a run stalled on a kink."""

from __future__ import annotations

import pytest

from posture import (
    Task,
    solve,
)

ca = pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

from posture.solvers.ipopt import (  # noqa: E402
    solve_ipopt,
)
from tests.solvers.ipopt.common import (  # noqa: E402
    SOFT_TASK,
)


def test_a_run_stalled_on_a_distance_kink_returns_its_best_iterate(tmp_path) -> None:
    # Without the shelf board the forearm settles where the side board's inner face (at the
    # wrist) and its front edge (at the elbow) are equally close: a kink of the potential,
    # on which IPOPT cycles. The monitor stops each such run and keeps its best iterate.
    path = tmp_path / "soft_shelf.toml"
    path.write_text(SOFT_TASK)
    task = Task.from_toml(path)
    result = solve_ipopt(task, task.initial)
    runs = result.info["runs"][result.info["start"]]["phases"]
    stalled = [run for run in runs if run["status"] == "User_Requested_Stop"]
    assert stalled and all(run["iterations"] < 200 for run in stalled)
    assert result.hard_goals_reached() and result.limits_held(tol=0.0)
    assert result.status in ("converged", "stalled")
    reference = solve(task, method="projection")
    assert result.objective <= reference.objective * (1 + 1e-3)
