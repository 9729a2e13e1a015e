"""Mi et al. 2004 on the reconstructed iowa15 model: the ten target points."""

from __future__ import annotations

import numpy as np
import pytest

from posture import Task, solve
from posture.humans import data_dir
from posture.humans.dh import load_dh_file

PAPER = load_dh_file(data_dir("humans") / "iowa15.toml").extras["paper_frame"]


@pytest.mark.parametrize("point", range(1, 11))
def test_catalogue_target_matches_the_paper_frame(point: int) -> None:
    task = Task.from_toml(f"mi2004_point{point:02d}")
    expected = 0.01 * np.array(PAPER["targets"][point - 1], dtype=float)
    np.testing.assert_allclose(task.goals[0].target, expected, atol=5e-5)


@pytest.mark.parametrize("point", range(1, 11))
def test_predicted_discomfort_is_no_worse_than_ga_dot(point: int) -> None:
    """GA-DOT's posture reaches the target; a local optimum from neutral must not cost more."""
    task = Task.from_toml(f"mi2004_point{point:02d}")
    result = solve(task)
    assert result.reached and result.limits_held()
    assert result.terms["discomfort"] <= PAPER["discomfort"][point - 1] + 1e-6
    # The paper's own posture is feasible for our model (to its printed precision).
    paper_q = np.array(PAPER["postures"][point - 1])
    ev = task.evaluate(paper_q)
    assert ev.goal_errors[0] < 5e-4
    assert ev.terms["discomfort"] == pytest.approx(PAPER["discomfort"][point - 1], rel=5e-4)
