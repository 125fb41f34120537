"""Scenarios: everything one comparison trial needs except the estimator.

One import for the three parts, each in its own module:

* :mod:`~filter_zoo.comparisons.scenarios.model`: the data model
  (:class:`Scenario`, :class:`StartDistribution`, :class:`PriorSpec`), its
  randomness and its documented limits;
* :mod:`~filter_zoo.comparisons.scenarios.builtins`: the built-in scenarios,
  :data:`SCENARIOS` (:func:`register_scenario` adds one);
* :mod:`~filter_zoo.comparisons.scenarios.logs`: scenarios that replay a recorded
  log, and the shipped real-data built-in (:data:`REAL_DATA_SCENARIO`, built on first use);
* :mod:`~filter_zoo.comparisons.scenarios.files`: scenario files (TOML), their
  schema (the estimators' declarative constraints) and :func:`get_scenario`,
  which takes a built-in name or a file.
"""

from __future__ import annotations

from filter_zoo.comparisons.scenarios.builtins import SCENARIOS, list_scenarios, register_scenario
from filter_zoo.comparisons.scenarios.files import (
    MAX_FILE_BYTES,
    check_document,
    get_scenario,
    load_scenario,
    scenario_from_dict,
)
from filter_zoo.comparisons.scenarios.logs import REAL_DATA_SCENARIO, LogScenario
from filter_zoo.comparisons.scenarios.model import (
    CONTROLLERS,
    MAX_DURATION,
    MAX_STEPS,
    PRIOR_KINDS,
    START_KINDS,
    PriorSpec,
    Scenario,
    StartDistribution,
    to_dict_fields,
)

__all__ = [
    "CONTROLLERS",
    "MAX_DURATION",
    "MAX_FILE_BYTES",
    "MAX_STEPS",
    "PRIOR_KINDS",
    "REAL_DATA_SCENARIO",
    "SCENARIOS",
    "START_KINDS",
    "LogScenario",
    "PriorSpec",
    "Scenario",
    "StartDistribution",
    "check_document",
    "get_scenario",
    "list_scenarios",
    "load_scenario",
    "register_scenario",
    "scenario_from_dict",
    "to_dict_fields",
]
