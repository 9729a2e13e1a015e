"""A study with ``method = "ipopt"``: rows stored, a resumed run completes them."""

from __future__ import annotations

import pytest

from posture.result import STATUSES
from posture.study.progress import StudyProgress
from posture.study.runner import run_study

from .conftest import SMALL, stored_rows, write_study

pytest.importorskip("casadi", reason="method 'ipopt' is an optional extra (posture[ipopt])")

#: SMALL (8 targets of the catalogue's right-hand reach, 4 per chunk) with IPOPT and the
#: projection method.
IPOPT_STUDY = SMALL.replace('methods = ["slsqp"]', 'methods = ["ipopt", "projection"]')


def test_ipopt_study_stores_rows_resumes_and_agrees_with_projection(tmp_path) -> None:
    assert IPOPT_STUDY != SMALL
    path = write_study(tmp_path, IPOPT_STUDY)
    out = tmp_path / "envelope.sqlite"
    commits: list[int] = []

    def interrupt_after_the_first_commit(progress: StudyProgress) -> None:
        commits.append(progress.stored)
        if len(commits) == 1:
            raise KeyboardInterrupt

    first = run_study(
        path, out, workers=1, progress=False, callback=interrupt_after_the_first_commit
    )
    assert first.interrupted and 0 < first.computed < first.total == 16
    kept = stored_rows(out)
    second = run_study(path, out, workers=1, progress=False, resume=True)
    assert not second.interrupted and second.stored_before == first.computed
    assert second.stored_before + second.computed == second.total
    rows = stored_rows(out)
    assert all(rows[key] == row for key, row in kept.items())
    by_method: dict[str, dict[int, dict]] = {"ipopt": {}, "projection": {}}
    for (_, method, idx), row in rows.items():
        by_method[method][idx] = row
    ipopt, projection = by_method["ipopt"], by_method["projection"]
    assert sorted(ipopt) == sorted(projection) == list(range(8))
    assert any(row["reached"] for row in ipopt.values())
    for idx, row in ipopt.items():
        assert row["status"] in STATUSES, row["message"]
        assert row["reached"] == projection[idx]["reached"], idx
        if row["reached"]:
            assert row["distance"] <= 1e-4 + 1e-9
            reference = projection[idx]["objective"]
            assert row["objective"] == pytest.approx(reference, rel=1e-3, abs=1e-9), idx
