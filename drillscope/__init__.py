"""drillscope: what the bit was doing, from surface drilling data.

The public API is imported lazily so that ``drillscope --help`` stays fast.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

_API = {
    "DrillString": "string.params",
    "Friction": "string.params",
    "load_string": "string.params",
    "dump_string": "string.params",
    "reduced_model": "string.reduced",
    "design": "string.design",
    "Scenario": "sim.scenario",
    "load_scenario": "sim.scenario",
    "load_preset": "sim.scenario",
    "preset_names": "sim.scenario",
    "simulate": "sim.simulate",
    "integrate": "sim.integrate",
    "Log": "io.log",
    "Channel": "io.log",
    "PI": "sim.controllers",
    "LQG": "sim.controllers",
    "OpenLoop": "sim.controllers",
    "DrillscopeError": "errors",
    "estimate": "estimation.estimator",
    "Estimates": "estimation.estimator",
    "state_model": "estimation.statespace",
    "read_log": "pipeline.api",
    "analyze": "pipeline.api",
    "Settings": "pipeline.settings",
    "load_settings": "pipeline.settings",
    "Analysis": "pipeline.analysis",
    "summary": "pipeline.analysis",
    "sensor_noise": "estimation.sensornoise",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module 'drillscope' has no attribute {name!r}")
