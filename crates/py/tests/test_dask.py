"""A sweep spread over a dask.distributed cluster equals the local one, bit for bit."""

import math

import pytest

distributed = pytest.importorskip("distributed")


def test_a_distributed_sweep_equals_the_local_one(bellows):
    from distributed import Client, LocalCluster

    grid = dict(p_high=["60 kPa", "70 kPa", "80 kPa"], dp=["5 kPa", "10 kPa"], duration="30 s")
    rows = ("full", "core")
    local = {r: bellows.sweep(row=r, **grid) for r in rows}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            remote = {r: bellows.sweep(client=client, row=r, **grid) for r in rows}
    for r in rows:
        assert len(remote[r]) == len(local[r]) == 3 + 3 * 2
        for a, b in zip(local[r].rows(), remote[r].rows()):
            for k, v in a.items():
                w = b[k]
                assert v == w or (isinstance(v, float) and math.isnan(v) and math.isnan(w)), (r, k)
    # The workers honoured the row's content: a core row has no exergy account.
    assert all(math.isnan(x["exergy_supplied_mwh_per_cycle"]) for x in remote["core"].rows())
    assert all(x["exergy_supplied_mwh_per_cycle"] > 0 for x in remote["full"].rows())
