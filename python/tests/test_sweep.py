"""A small sweep on a Dask LocalCluster bound to 127.0.0.1 gives the same rows as a serial loop."""

import pytest

import brakeblend as bb
from brakeblend import sweep

distributed = pytest.importorskip("distributed")


CASES = sweep.grid(
    run=["stop"],
    strategy=["series", "nmpc"],
    road=["dry", "wet"],
    **{"body.mass_kg": [1500.0, 1900.0]},
)


def test_the_grid_is_the_product():
    assert len(CASES) == 8
    assert {(c["strategy"], c["road"], c["vehicle"]["body.mass_kg"]) for c in CASES} == {
        (s, r, m) for s in ("series", "nmpc") for r in ("dry", "wet") for m in (1500.0, 1900.0)
    }


def test_a_dask_sweep_gives_the_serial_rows():
    serial = sweep.run_serial(CASES)
    with distributed.LocalCluster(
        host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        assert all(w.startswith("tcp://127.0.0.1:") for w in client.scheduler_info()["workers"])
        parallel = sweep.run_dask(CASES, client)
        batched = sweep.run_dask(CASES, client, batch=3)
    assert len(parallel) == len(serial) == len(batched) == 8
    assert sweep.same_rows(parallel, serial) and sweep.same_rows(batched, serial)
    # The rows are the runs themselves.
    by = {(r["strategy"], r["road"], r["body.mass_kg"]): r for r in serial}
    assert all(r["wall_s"] > 0 for r in parallel)
    assert by[("series", "dry", 1500.0)]["recovery_rate"] == bb.stop(
        bb.Vehicle.from_dict({"body.mass_kg": 1500.0}), strategy="series", road="dry", record=False
    ).eta_reg
    assert by[("nmpc", "wet", 1900.0)]["road"] == "wet"
    assert by[("series", "dry", 1900.0)]["stop.stopped"] is True
