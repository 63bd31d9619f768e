"""The bit-friction law's levels fitted from an estimate: what the simulator needs at a stand.

The simulator's bit (drillscope.sim.friction, eqs 10-15) turns a weight on bit ``W`` and the
collar radius ``R`` into a torque through the dimensionless law ``f``: ``T = W·R·f``. An
estimate (drillscope.estimation) gives the bit-rock torque ``T̂`` and the bit speed ``ω̂``
along the log. Two of their levels fix the law's scale and its static peak:

* the **dynamic level** ``T_dyn``: the median of ``T̂`` over the samples where the bit turns
  faster than the mean surface speed (sliding fast, past the Stribeck drop);
* the **static level** ``T_stat``: the :data:`STATIC_PERCENTILE` percentile of ``T̂``, the
  torque the bit holds just before it breaks free; given a block length (a detector
  window's), the median over the blocks of each block's percentile, so that one transient
  (the estimate's torque as the bit is picked up off bottom at a stand's end: on the third
  test well it set a whole stand's percentile, 1.365 times the dynamic level against its
  blocks' 1.309 to 1.321) does not.

They are mapped onto the law as follows. The paper's law, run in the simulator, puts these
two statistics at :data:`DYNAMIC_LEVEL` and :data:`STATIC_LEVEL` times ``W·R`` (measured on
the ``well`` preset's truth, four stands from 1,000 to 3,000 m: 1.003 to 1.005 and 1.350 to
1.353; the estimate with the right string gives 1.001 to 1.013 and 1.323 to 1.335). So

* the **WOB scale** ``k = T_dyn / (DYNAMIC_LEVEL · W_logged · R)``: the simulated weight is
  ``k`` times the logged one (a weight indicator's error and the law's coefficient are one
  factor to the simulator, since only ``W·R·f`` enters it);
* the **Stribeck factor** ``α1`` of ``f₊`` scales with the static excess:
  ``α1 = α1_paper · (T_stat/T_dyn − 1) / (STATIC_LEVEL/DYNAMIC_LEVEL − 1)`` (the peak of
  ``f₊``'s Stribeck term above its dynamic level is proportional to ``α1``; first order),
  within :data:`ALPHA1_RANGE` times the paper's.

Every other constant stays the paper's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..string.params import Friction

__all__ = ["FrictionFit", "fit_friction", "torque_levels", "DYNAMIC_LEVEL", "STATIC_LEVEL", "STATIC_PERCENTILE",
           "MIN_SAMPLES"]

#: The dynamic level of the paper's law in the simulator, a multiple of ``W·R`` [-] (module notes).
DYNAMIC_LEVEL = 1.004
#: The static level (the :data:`STATIC_PERCENTILE` percentile of the bit torque) [-].
STATIC_LEVEL = 1.351
#: Percentile of the estimated bit torque taken as its static level [%].
STATIC_PERCENTILE = 99.5
#: The fitted ``α1`` is held within these multiples of the given law's [-].
ALPHA1_RANGE = (0.25, 4.0)
#: Fewer samples of a fast-sliding bit than this leave the levels unfitted.
MIN_SAMPLES = 50


@dataclass(frozen=True)
class FrictionFit:
    """The fitted levels and what they make of the law.

    Attributes
    ----------
    dynamic_torque, static_torque : float
        ``T_dyn`` and ``T_stat`` of the estimate [N·m].
    wob_scale : float
        Simulated weight over the logged weight [-].
    friction : Friction
        The law with the fitted ``α1``.
    samples : int
        Samples the dynamic level was taken over.
    """

    dynamic_torque: float
    static_torque: float
    wob_scale: float
    friction: Friction
    samples: int

    def as_dict(self) -> dict[str, Any]:
        """The ``friction`` entry of a stand's advice (SI)."""
        return {"dynamic_torque_nm": self.dynamic_torque, "static_torque_nm": self.static_torque,
                "static_ratio": self.static_torque / self.dynamic_torque, "wob_scale": self.wob_scale,
                "alpha1": self.friction.alpha1, "samples": self.samples}


def torque_levels(bit_speed: np.ndarray, torque: np.ndarray, surface_speed: float, time: np.ndarray | None = None,
                  block: float | None = None) -> tuple[float, float, int] | None:
    """The dynamic and static levels of an estimated bit torque (module notes).

    Parameters
    ----------
    bit_speed : ndarray
        Estimated bit speed [rad/s].
    torque : ndarray
        Estimated bit-rock (friction) torque over the same samples [N·m].
    surface_speed : float
        The mean surface speed [rad/s].
    time : ndarray, optional
        The samples' times [s], with ``block``.
    block : float, optional
        Block length [s] over which the static level is taken block by block (module notes);
        None: over all the samples at once.

    Returns
    -------
    (float, float, int) or None
        ``T_dyn`` and ``T_stat`` [N·m] and the samples ``T_dyn`` was taken over; None where
        fewer than :data:`MIN_SAMPLES` samples slide fast or the dynamic level is not positive.
    """
    ok = np.isfinite(bit_speed) & np.isfinite(torque)
    w, t = np.asarray(bit_speed)[ok], np.asarray(torque)[ok]
    fast = w > surface_speed
    if int(fast.sum()) < MIN_SAMPLES:
        return None
    dynamic = float(np.median(t[fast]))
    peaks: list[float] = []
    if time is not None and block is not None and block > 0:
        times = np.asarray(time)[ok]
        edges = np.flatnonzero(np.diff(np.floor((times - times[0]) / block).astype(np.int64))) + 1
        peaks = [np.percentile(part, STATIC_PERCENTILE) for part in np.split(t, edges) if part.size >= MIN_SAMPLES]
    static = float(np.median(peaks)) if peaks else float(np.percentile(t, STATIC_PERCENTILE))
    if not (dynamic > 0 and math.isfinite(static)):
        return None
    return dynamic, static, int(fast.sum())


def fit_friction(bit_speed: np.ndarray, torque: np.ndarray, surface_speed: float, wob: float, radius: float,
                 base: Friction, time: np.ndarray | None = None, block: float | None = None) -> FrictionFit | None:
    """Fit the dynamic and static levels (module notes) of one stand.

    Parameters
    ----------
    bit_speed : ndarray
        Estimated bit speed over the stand's drilling samples [rad/s].
    torque : ndarray
        Estimated bit-rock (friction) torque over the same samples [N·m].
    surface_speed : float
        The stand's mean surface speed [rad/s].
    wob : float
        The stand's logged weight on bit [N].
    radius : float
        The string's collar radius ``R`` [m].
    base : Friction
        The law whose ``α1`` is refitted (the string's).
    time, block
        As for :func:`torque_levels`.

    Returns
    -------
    FrictionFit or None
        None where :func:`torque_levels` finds no levels or the weight or radius is not positive.
    """
    levels = torque_levels(bit_speed, torque, surface_speed, time, block)
    if levels is None or not (wob > 0 and radius > 0):
        return None
    dynamic, static, samples = levels
    excess = max(static / dynamic - 1.0, 0.0) / (STATIC_LEVEL / DYNAMIC_LEVEL - 1.0)
    lo, hi = ALPHA1_RANGE
    alpha1 = base.alpha1 * min(max(excess, lo), hi)
    return FrictionFit(dynamic_torque=dynamic, static_torque=static, wob_scale=dynamic / (DYNAMIC_LEVEL * wob * radius),
                       friction=replace(base, alpha1=alpha1), samples=samples)
