"""Planning chunks: a chunk stored in part resumes warm from the stored row."""

from __future__ import annotations

from posture.study import worker
from posture.study.chunks import plan_chunks
from posture.study.runner import run_study
from posture.study.spec import Study
from posture.study.store import ResultStore

from .conftest import stored_rows


def test_resume_within_a_chunk_warm_starts_from_the_stored_row(
    tmp_path, monkeypatch, resume_study_file, reference_rows
):
    out = tmp_path / "r.sqlite"
    calls = {"n": 0}
    real = worker.solve_target

    def interrupt_at_the_seventh(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 7:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    study = Study.from_toml(resume_study_file)
    monkeypatch.setattr(worker, "solve_target", interrupt_at_the_seventh)
    run = run_study(study, out, workers=1, progress=False)
    assert run.interrupted and run.computed == 6
    monkeypatch.setattr(worker, "solve_target", real)
    with ResultStore.open(out) as store:
        chunks = plan_chunks(study, store)
    # The second chunk was cut after 2 targets: its rest starts warm from the stored row.
    assert chunks[0].indices == tuple(int(i) for i in study.grid.order[6:8])
    assert chunks[0].seed is not None
    run = run_study(study, out, workers=1, progress=False, resume=True)
    assert run.complete and run.stored_before == 6
    assert stored_rows(out) == reference_rows
