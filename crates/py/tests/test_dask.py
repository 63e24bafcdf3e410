"""A sweep spread over a dask.distributed cluster equals the local one, bit for bit."""

import math

import pytest

distributed = pytest.importorskip("distributed")


def test_a_distributed_sweep_equals_the_local_one(bellows):
    from distributed import Client, LocalCluster

    grid = dict(p_high=["60 kPa", "70 kPa", "80 kPa"], dp=["5 kPa", "10 kPa"], duration="30 s")
    local = bellows.sweep(**grid)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            remote = bellows.sweep(client=client, **grid)
    assert len(remote) == len(local) == 3 + 3 * 2
    for a, b in zip(local.rows(), remote.rows()):
        for k, v in a.items():
            w = b[k]
            assert v == w or (isinstance(v, float) and math.isnan(v) and math.isnan(w)), k
