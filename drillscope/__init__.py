"""drillscope: what the bit was doing, from surface drilling data.

The public API is imported lazily so that ``drillscope --help`` stays fast.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

__version__ = "0.1.0"

_API = {
    "DrillString": "params",
    "Friction": "params",
    "load_string": "params",
    "dump_string": "params",
    "reduced_model": "reduced",
    "design": "design",
    "Scenario": "scenario",
    "load_scenario": "scenario",
    "load_preset": "scenario",
    "preset_names": "scenario",
    "simulate": "simulate",
    "integrate": "integrate",
    "Log": "log",
    "Channel": "log",
    "PI": "controllers",
    "LQG": "controllers",
    "OpenLoop": "controllers",
    "DrillscopeError": "errors",
    "estimate": "estimation",
    "Estimates": "estimation",
    "state_model": "statespace",
    "sensor_noise": "sensornoise",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module 'drillscope' has no attribute {name!r}")
