"""aevtool: optimal energy management of autonomous electric vehicles in cold weather.

The public API, in one namespace::

    import aevtool as aev
    p = aev.load_preset("paper")
    res = aev.simulate(p, aev.case_study_1(), aev.MPCStrategy())
    res.timeseries, res.summary          # pandas DataFrame, dict (docs/output-contract.md)
    res.write("out/run"); res.plot()

Importing the package is cheap: every name below is loaded on first use (PEP 562), so CoolProp,
CVXPY, python-control and matplotlib load only when a model, the MPC, the loops or a figure needs
them. The package's layers are described in ``docs/architecture.md``.
"""
from __future__ import annotations

import importlib
from typing import Any

from .version import __version__ as __version__

# public name -> module that defines it ("module:name" where it has another name there)
_API = {
    # parameters
    "Params": "aevtool.params", "ParameterError": "aevtool.params", "load_preset": "aevtool.params",
    "available_presets": "aevtool.params",
    # profiles of one variable
    "Sinusoid": "aevtool.models.profiles", "Tabulated": "aevtool.models.profiles", "constant": "aevtool.models.profiles",
    # plant, scenario and the closed loop
    "Plant": "aevtool.sim.plant", "PlantState": "aevtool.sim.plant", "Command": "aevtool.sim.plant",
    "initial_state": "aevtool.sim.plant", "Scenario": "aevtool.sim.scenario", "ScenarioError": "aevtool.sim.scenario",
    "simulate": "aevtool.sim.simulate", "SimResult": "aevtool.sim.simulate",
    "Strategy": "aevtool.sim.strategy", "StrategyBase": "aevtool.sim.strategy", "CommandError": "aevtool.sim.strategy",
    # strategies
    "MPCStrategy": "aevtool.control.mpc.strategy", "PropulsionPriority": "aevtool.control.baselines",
    "HeatFromStart": "aevtool.control.baselines", "DistancePreheat": "aevtool.control.baselines",
    "make_strategy": "aevtool.control.registry", "STRATEGIES": "aevtool.control.registry",
    # studies
    "case_study_1": "aevtool.studies.case_studies", "case_study_2": "aevtool.studies.case_studies",
    "run_comparison": "aevtool.studies.comparison", "meets_requirements": "aevtool.studies.runner",
    "read_comparison": "aevtool.studies.comparison", "case_study_3": "aevtool.studies.case_studies",
    "load_cycle": "aevtool.studies.drive_cycle", "cycle_scenario": "aevtool.studies.drive_cycle",
    # the command line's verbs: each returns a result that writes (and reads back) what the command writes
    "charge": "aevtool.studies.charging:parked_charge", "ChargeResult": "aevtool.sim.charge",
    "pareto": "aevtool.studies.pareto", "ParetoResult": "aevtool.studies.pareto",
    "validate": "aevtool.studies.validate", "ValidationResult": "aevtool.studies.validate",
    "trip": "aevtool.studies.trip_study", "TripStudy": "aevtool.studies.trip_study",
}

__all__ = sorted(_API)


def __getattr__(name: str) -> Any:
    where = _API.get(name)
    if where is None:
        raise AttributeError(f"module 'aevtool' has no attribute {name!r}")
    module, _, attr = where.partition(":")   # "module:attr" where the API's name is not the module's
    value = getattr(importlib.import_module(module), attr or name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
