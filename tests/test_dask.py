"""A sweep on a Dask cluster gives the table of a local run, the two share stored results, and
a sample on a worker that shares the output folder keeps its finished steps.

The cluster is a real ``dask.distributed.LocalCluster`` on the loopback interface, reached
through its tcp:// address as a remote one would be (one in-process worker with two threads, to
stay light on a two-core machine).
"""

from __future__ import annotations

import os
from pathlib import Path

import polars as pl
import pytest

distributed = pytest.importorskip("dask.distributed")

from test_sweep import CALL_LOG, _log_call, calls, collision, small_study  # noqa: E402

from graindem.studies import Sweep, SweepError, progress  # noqa: E402

FAIL_FLAG = "GRAINDEM_TEST_FAIL_FLAG"


def kept_rows(sample) -> pl.DataFrame:
    """Two rows, each kept as the built-in function keeps its probed states
    (:func:`graindem.studies.progress.row`); the second raises, as a worker lost halfway, while
    the file named by ``GRAINDEM_TEST_FAIL_FLAG`` exists, and removes it."""

    def make(k: int) -> dict:
        _log_call(sample)
        flag = Path(os.environ[FAIL_FLAG])
        if k == 1 and flag.exists():
            flag.unlink()
            raise RuntimeError("lost halfway")
        return {"state": float(k)}

    return pl.DataFrame([progress.row(k, lambda k=k: make(k)) for k in range(2)])


@pytest.fixture(scope="module")
def scheduler():
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def test_dask_table_equals_local_table(tmp_path, scheduler):
    assert scheduler.startswith("tcp://127.0.0.1:")
    local = Sweep(small_study(), tmp_path / "local", collision).run(workers=0, progress=False)
    remote = Sweep(small_study(), tmp_path / "dask", collision).run(scheduler=scheduler,
                                                                    progress=False)
    assert (remote.computed, remote.reused) == (6, 0)
    assert remote.table.equals(local.table)


def test_results_from_the_cluster_are_reused_locally(tmp_path, scheduler, monkeypatch):
    out = tmp_path / "out"
    Sweep(small_study(friction=[0.0, 1.0]), out, collision).run(scheduler=scheduler,
                                                                progress=False)
    log = tmp_path / "calls.log"
    monkeypatch.setenv("GRAINDEM_TEST_CALL_LOG", str(log))
    result = Sweep(small_study(), out, collision).run(workers=0, progress=False)
    assert (result.computed, result.reused) == (2, 4)
    assert len(calls(log)) == 2
    again = Sweep(small_study(), out, collision).run(scheduler=scheduler, progress=False)
    assert (again.computed, again.reused) == (0, 6)
    assert again.table.equals(result.table)


def test_a_sample_on_a_worker_that_shares_the_folder_keeps_its_finished_steps(
        tmp_path, scheduler, monkeypatch):
    """The worker (in this process) sees the output folder: the sample that failed at its
    second row kept the first, and the rerun on the cluster computes only the second."""
    log, flag = tmp_path / "calls.log", tmp_path / "fail"
    monkeypatch.setenv(CALL_LOG, str(log))
    monkeypatch.setenv(FAIL_FLAG, str(flag))
    flag.touch()
    sweep = Sweep(small_study(friction=[0.0], seeds=[1]), tmp_path / "out", kept_rows)
    with pytest.raises(SweepError, match="lost halfway"):
        sweep.run(scheduler=scheduler, progress=False)
    work = sweep.work_path(sweep.samples[0])
    assert sorted(p.name for p in work.iterdir()) == ["row0.parquet", "seconds.json"]
    assert sweep.progress().stages_done == 1
    assert len(sweep.timing().states) == 1
    result = sweep.run(scheduler=scheduler, progress=False)
    assert len(calls(log)) == 3  # row 0 once; row 1 failed, then done
    assert result.table["state"].to_list() == [0.0, 1.0]
    assert not work.exists()
