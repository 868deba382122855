"""A sweep on a Dask cluster gives the table of a local run, and the two share stored results.

The cluster is a real ``dask.distributed.LocalCluster`` on the loopback interface, reached
through its tcp:// address as a remote one would be (one in-process worker with two threads, to
stay light on a two-core machine).
"""

from __future__ import annotations

import pytest

distributed = pytest.importorskip("dask.distributed")

from test_sweep import calls, collision, small_study  # noqa: E402

from graindem.studies import Sweep  # noqa: E402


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
