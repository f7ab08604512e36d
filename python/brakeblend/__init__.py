"""brakeblend: closed-loop simulation and NMPC control of cooperative regenerative braking
in a front-wheel-drive electric car (Chu et al., World Electr. Veh. J. 2021, 12, 173).

The Python API of the brakeblend Rust crate (``docs/python.md``)::

    import brakeblend as bb

    car = bb.Vehicle.default()
    run = bb.simulate(car, bb.Cycle.from_resource("wltc3b"), strategy="series")
    print(run.summary["recovery_rate"])          # η_reg, as summary.json has it
    df = run.to_dataframe()                       # the time series (timeseries.csv's columns)
    table = bb.compare(car)                       # the paper's WLTC comparison
    print(table.markdown)

Every object pickles (for Dask, Ray, multiprocessing); runs release the GIL; bad input raises
``ValueError`` with the library's message, a missing file ``FileNotFoundError``, a failed
energy audit ``RuntimeError``.
"""

from . import sweep  # noqa: F401  (brakeblend.sweep)
from ._brakeblend import (
    ENERGY_BALANCE_TOLERANCE,
    LIBRARY_VERSION,
    Comparison,
    Cycle,
    RunResult,
    Vehicle,
    __version__,
    compare,
    example_problem,
    list_roads,
    list_scenarios,
    list_strategies,
    load_faults,
    scenario,
    simulate,
    solve,
    stop,
)

__all__ = [
    "ENERGY_BALANCE_TOLERANCE",
    "LIBRARY_VERSION",
    "Comparison",
    "Cycle",
    "RunResult",
    "Vehicle",
    "__version__",
    "compare",
    "example_problem",
    "flatten",
    "list_roads",
    "list_scenarios",
    "list_strategies",
    "load_faults",
    "scenario",
    "simulate",
    "solve",
    "stop",
    "sweep",
]


def flatten(d, prefix=""):
    """A nested dict (a summary, a vehicle's ``to_dict()``) as one level of dotted keys
    (``{"energy_kj": {"regen_battery": 1.0}}`` → ``{"energy_kj.regen_battery": 1.0}``); lists
    stay values. Handy for one table row per run in a sweep."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.update(flatten(v, key))
        else:
            out[key] = v
    return out
