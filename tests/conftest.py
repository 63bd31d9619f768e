"""Shared fixtures: preset simulations are run once per test session."""

from __future__ import annotations

import importlib.util
import math
import socket
import sys
from functools import lru_cache

import numpy as np
import pytest

from drillscope.sim.scenario import load_preset
from drillscope.sim.simulate import Simulation, simulate


@lru_cache(maxsize=None)
def preset_simulation(name: str) -> Simulation:
    return simulate(load_preset(name))


@pytest.fixture(scope="session")
def pi_sim() -> Simulation:
    return preset_simulation("pi")


@pytest.fixture(scope="session")
def lqg_sim() -> Simulation:
    return preset_simulation("lqg")


def after(sim: Simulation, t0: float) -> tuple[np.ndarray, np.ndarray]:
    """Time and true bit speed from ``t0`` on."""
    t = sim.trajectory.t
    m = t >= t0
    return t[m], sim.trajectory.states[m, 7]


def assert_one_sentence(message: str, path) -> None:  # type: ignore[no-untyped-def]
    """A DrillscopeError message: starts with the file, one line, ends with a full stop."""
    assert message.startswith(str(path)) and "\n" not in message and message.endswith("."), message


def assert_cli_error(err: str, path=None) -> None:  # type: ignore[no-untyped-def]
    """What a failed command printed on stderr: one 'drillscope: error:' line, no traceback,
    naming the file when one is given."""
    err = err.strip()
    assert err.startswith("drillscope: error: ") and "\n" not in err and "Traceback" not in err, err
    if path is not None:
        assert str(path) in err, err


def free_port() -> int:
    """A TCP port nothing listens on now (the system's pick): tests never assume one is free."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def assert_same_document(a, b, rel: float, abs_: float, path: str = "") -> None:  # type: ignore[no-untyped-def]
    """Two JSON documents (summaries of one log by two paths) alike: the same keys and list
    lengths, floats within ``rel`` relative or ``abs_`` absolute, everything else equal;
    ``path`` names the first difference."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, set(a) ^ set(b))
        for k in a:
            assert_same_document(a[k], b[k], rel, abs_, f"{path}/{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), (path, len(a), len(b) if isinstance(b, list) else b)
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_document(x, y, rel, abs_, f"{path}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=rel, abs_tol=abs_), (path, a, b)
    else:
        assert a == b, (path, a, b)


def load_tool(name: str):  # type: ignore[no-untyped-def]
    """The script ``tools/<name>.py`` as a module (the tools are scripts, not a package)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location(f"drillscope_tools_{name}", root / "tools" / f"{name}.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module
