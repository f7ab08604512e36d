"""Parameter sweeps: a grid of cases, one table row per run, serially or on a Dask cluster.

A *case* is a plain dict (picklable, JSON-able)::

    {"run": "wltc3b",                 # an embedded cycle, a CSV path, "stop" or "scenario:NAME"
     "strategy": "series",
     "road": "dry",                   # not for scenarios
     "vehicle": {"body.mass_kg": 1600.0, "motor.regen_peak_torque_nm": 150.0},
     "options": {"soc0": 0.8}}        # any keyword option of simulate/stop/scenario

``run_case`` runs one and returns its row: the case's inputs (``run``, ``strategy``, ``road``
and every vehicle override under its dotted key) and the summary's numbers flattened to dotted
columns (``recovery_rate``, ``energy_kj.regen_battery``, ``stop.stopping_distance_m``, ...),
without the wall-clock ``timing`` and the ``provenance`` sections, plus ``wall_s``, the run's
own wall-clock seconds in the worker, and ``worker_rss_mb``, the worker's peak memory. Two
sweeps of the same cases give the same rows except those two.

    cases = grid(run=["wltc3b"], strategy=["series", "nmpc"], road=["dry", "wet"],
                 **{"body.mass_kg": [1500.0, 1900.0]})
    rows = run_serial(cases, progress=True)           # or run_dask(cases, client)
"""

import itertools
import sys
import time

from . import _brakeblend as _bb

#: The case keys that are not vehicle parameters.
CASE_KEYS = ("run", "strategy", "road", "options")


def grid(run=("wltc3b",), strategy=("series",), road=("dry",), options=None, **vehicle_axes):
    """The Cartesian product of the axes as a list of cases. ``vehicle_axes`` are dotted vehicle
    keys (pass them as ``**{"body.mass_kg": [...]}``) with their values; ``options`` (a dict) is
    shared by every case."""
    names = list(vehicle_axes)
    cases = []
    for r, s, rd, *values in itertools.product(run, strategy, road, *(vehicle_axes[n] for n in names)):
        cases.append(
            {
                "run": r,
                "strategy": s,
                "road": rd,
                "vehicle": dict(zip(names, values)),
                "options": dict(options or {}),
            }
        )
    return cases


def _flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.update(_flatten(v, key))
        elif not isinstance(v, list):
            out[key] = v
    return out


def run_case(case):
    """Runs one case (module docstring) without recording the time series; returns its row."""
    t0 = time.perf_counter()
    vehicle = _bb.Vehicle.from_dict(case.get("vehicle", {}))
    options = dict(case.get("options", {}))
    options.setdefault("record", False)
    run = case.get("run", "wltc3b")
    strategy = case.get("strategy", "series")
    if run == "stop":
        result = _bb.stop(vehicle, strategy=strategy, road=case.get("road", "dry"), **options)
    elif run.startswith("scenario:"):
        result = _bb.scenario(run.split(":", 1)[1], vehicle, strategy=strategy, **options)
    else:
        result = _bb.simulate(vehicle, run, strategy=strategy, road=case.get("road", "dry"), **options)
    summary = result.summary
    summary.pop("timing", None)
    summary.pop("provenance", None)
    row = {"run": run, "strategy": strategy, "road": case.get("road", "dry")}
    row.update(case.get("vehicle", {}))
    row.update(_flatten(summary))
    row["wall_s"] = time.perf_counter() - t0
    row["worker_rss_mb"] = _max_rss_mb()
    return row


def _max_rss_mb():
    """The process's peak resident memory so far, MB (0 where the platform does not say)."""
    try:
        import resource

        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        return rss / 1024.0 if sys.platform != "darwin" else rss / 1024.0**2
    except (ImportError, OSError):
        return 0.0


def run_batch(cases):
    """``run_case`` for each case of a batch, in order (one task of ``run_dask(batch=N)``)."""
    return [run_case(c) for c in cases]


def run_serial(cases, progress=False):
    """Every case in this process, in order; ``progress=True`` shows a bar on stderr (tqdm if
    installed)."""
    it = cases
    if progress:
        try:
            from tqdm import tqdm

            it = tqdm(cases, desc="sweep", unit="run")
        except ImportError:
            pass
    return [run_case(c) for c in it]


def run_dask(cases, client, progress=False, batch=1):
    """Every case on a Dask ``distributed`` cluster (``client``), ``batch`` cases per task (1:
    one task per run; for 10^5 runs and more, batches of 50-500 keep the scheduler's per-task
    cost negligible, docs/scaling.md); rows in the order of ``cases``. ``progress=True`` shows
    a bar on stderr as tasks finish."""
    cases = list(cases)
    if batch < 1:
        raise ValueError(f"batch {batch} must be >= 1")
    batches = [cases[i : i + batch] for i in range(0, len(cases), batch)]
    futures = client.map(run_batch, batches, pure=False)
    if progress:
        try:
            from distributed import as_completed
            from tqdm import tqdm

            with tqdm(total=len(cases), desc="sweep", unit="run") as bar:
                for f in as_completed(futures):
                    bar.update(len(f.result()))
        except ImportError:
            pass
    return [row for rows in client.gather(futures) for row in rows]


def same_rows(a, b, ignore=("wall_s", "worker_rss_mb")):
    """Whether two lists of rows are equal, every column but ``ignore``."""
    strip = lambda rows: [{k: v for k, v in r.items() if k not in ignore} for r in rows]  # noqa: E731
    return strip(a) == strip(b)
