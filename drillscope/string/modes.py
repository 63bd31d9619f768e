"""The lumped string's torsional modes: its natural periods, top drive held, bit free."""

from __future__ import annotations

import numpy as np

from .params import DrillString

__all__ = ["held_chain", "chain_periods", "natural_period"]


def held_chain(a: float, b: float, c: float) -> np.ndarray:
    """The chain's matrix of three springs (or dampers) ``a, b, c`` [N·m/rad or N·m·s/rad]
    (pipe, collars, bit), top drive held."""
    return np.array([[a + b, -b, 0.0], [-b, b + c, -c], [0.0, -c, c]])


def chain_periods(string: DrillString) -> np.ndarray:
    """Undamped natural periods [s] of the chain, top drive held, bit free, longest first."""
    M = np.diag([string.Jp, string.Jc, string.Jb])
    K = held_chain(string.kp, string.kc, string.kb)
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)
    return 2 * np.pi / np.sqrt(w2)


def natural_period(string: DrillString) -> float:
    """First torsional natural period [s] of the string: undamped, top drive held, bit free
    (the pipe, collar and bit inertias on kp, kc, kb)."""
    return float(chain_periods(string)[0])
