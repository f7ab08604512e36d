from typing import Any, Dict

from . import sweep as sweep
from ._brakeblend import (
    ENERGY_BALANCE_TOLERANCE as ENERGY_BALANCE_TOLERANCE,
    LIBRARY_VERSION as LIBRARY_VERSION,
    Comparison as Comparison,
    Cycle as Cycle,
    RunResult as RunResult,
    Vehicle as Vehicle,
    __version__ as __version__,
    compare as compare,
    example_problem as example_problem,
    list_roads as list_roads,
    list_scenarios as list_scenarios,
    list_strategies as list_strategies,
    load_faults as load_faults,
    scenario as scenario,
    simulate as simulate,
    solve as solve,
    stop as stop,
)

def flatten(d: Dict[str, Any], prefix: str = "") -> Dict[str, Any]: ...
