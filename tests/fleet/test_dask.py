"""``mavframes batch --scheduler`` on a real Dask cluster (a scheduler and two worker processes on
127.0.0.1): the same dataset as the local pool, and the dashboard's address printed."""

from __future__ import annotations

import urllib.request

import pandas as pd
import pyarrow.dataset as pads
import pyarrow.parquet as pq
import pytest

from support.fleet import files_under, mavframes_batch
from support.ports import free_tcp_port

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address="127.0.0.1:0",
    ) as c:
        yield c


def _rows(root) -> pd.DataFrame:
    t = pads.dataset(root / "rows", partitioning="hive").to_table().to_pandas()
    t["sysid"] = t["sysid"].astype(int)
    t["date"] = t["date"].astype(str)
    keys = ["log_id", "sysid", "compid", "time_unix_s"]
    return t.sort_values(keys, kind="stable").reset_index(drop=True)


def test_a_cluster_writes_the_same_dataset_as_the_local_pool(
    cluster, local_batch, inputs, tmp_path
):
    local, _ = local_batch
    out = tmp_path / "fleet"
    done = mavframes_batch(*inputs, "--out", out, "--scheduler", cluster.scheduler_address)
    assert done.returncode == 0, done.stderr
    (line,) = [x for x in done.stderr.splitlines() if x.startswith("Dask dashboard: ")]
    url = line.removeprefix("Dask dashboard: ")
    assert url == cluster.dashboard_link
    with urllib.request.urlopen(url, timeout=10) as page:  # the dashboard answers
        assert page.status == 200
    for name in ("flights.parquet", "errors.parquet"):
        got, want = pq.read_table(out / name), pq.read_table(local / name)
        assert got.schema == want.schema
        pd.testing.assert_frame_equal(got.to_pandas(), want.to_pandas(), check_exact=True)
    pd.testing.assert_frame_equal(_rows(out), _rows(local))
    same = {p for p in files_under(local) if p.startswith("rows/")}
    assert {p for p in files_under(out) if p.startswith("rows/")} == same
    # the cluster's workers ran it, both of them, one task per log
    with distributed.Client(cluster) as client:
        ran = client.run(lambda dask_worker: dask_worker.state.executed_count)
    assert len(ran) == 2 and min(ran.values()) > 0
    assert sum(ran.values()) == len(pq.read_table(out / "_state" / "paths.parquet"))


def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path, fleet_logs):
    port = free_tcp_port()  # nobody listens on it
    done = mavframes_batch(
        fleet_logs / "calm.tlog", "--out", tmp_path / "f", "--scheduler", f"tcp://127.0.0.1:{port}"
    )
    assert done.returncode == 2 and "cannot reach the Dask scheduler" in done.stderr, done.stderr
