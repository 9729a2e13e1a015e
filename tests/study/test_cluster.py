from __future__ import annotations

import logging
import os
import signal

import pytest

from posture.study.runner import run_study
from posture.study.spec import Study

from .conftest import assert_rows_close, stored_rows

# Dask is the optional `dist` extra; without it there is no cluster to test.
distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    ) as local:
        yield local


def test_dask_run_stores_the_rows_of_the_local_run(
    cluster, tmp_path, resume_study_file, reference_rows
):
    out = tmp_path / "dask.sqlite"
    run = run_study(
        Study.from_toml(resume_study_file), out, scheduler=cluster.scheduler_address, progress=False
    )
    assert run.backend == "dask" and run.workers == 2
    assert run.complete and not run.failed_chunks
    assert_rows_close(stored_rows(out), reference_rows)


def test_a_worker_killed_mid_study_loses_no_rows(
    cluster, tmp_path, resume_study_file, reference_rows
):
    out = tmp_path / "killed.sqlite"
    with distributed.Client(cluster, set_as_default=False) as client:
        pids = client.run(os.getpid)
        killed: list[int] = []

        def kill_one_worker(progress):
            if not killed and progress.computed >= 8:
                victim = next(iter(pids.values()))
                os.kill(victim, signal.SIGKILL)
                killed.append(victim)

        run = run_study(
            Study.from_toml(resume_study_file),
            out,
            client=client,
            progress=False,
            callback=kill_one_worker,
        )
    assert killed, "the study ended before a worker could be killed"
    assert run.complete and not run.failed_chunks
    assert_rows_close(stored_rows(out), reference_rows)
