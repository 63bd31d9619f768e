"""Model-fit check: does the string model explain the log?

Where the model and its noise levels are right, the Kalman filter's normalised sequential
innovations (:attr:`drillscope.estimation.Estimates.innovations`) are independent standard
normal variables. Three statistics test that, over the whole log and per window:

* the normalised innovation squared (NIS) per measured channel, ``mean(z²)``: 1 where the
  model fits, far above where the string or the noise levels are wrong (the prediction
  misses the measurements), below where the noise levels are too high;
* the coverage of the measurement residuals: the share of ``|z| ≤ 2``, 95.4 % for a normal
  variable;
* whiteness: the lag-one autocorrelation of ``z``, 0 for independent innovations.

Bounds (measured, docs/model.md "Model fit"): on the simulated sample logs the NIS per
channel is 0.87 to 1.00, the coverage 94 to 97 % and the lag-one autocorrelation at most
0.24 in magnitude; on the real rig export (1 Hz, the paper's string) they are 75, 76 % and
−0.89. A fit is consistent when the NIS per channel lies within [:data:`NIS_LOW`,
:data:`NIS_HIGH`] (widened to the two-sided 99.9 % interval of the chi-square mean where a
window has few samples), every channel's coverage is at least :data:`COVERAGE_LOW`, and the
autocorrelation is at most :data:`WHITENESS` in magnitude (the last two over the whole log
only: a window's coverage of a few dozen samples is too noisy to test).

Where the fit is inconsistent, the estimates' standard deviations are widened by
``sqrt(NIS)`` (:func:`std_scale`) so that their ±2σ bands are not narrower than the
innovations show.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["NIS_LOW", "NIS_HIGH", "COVERAGE_LOW", "WHITENESS", "fit_statistics", "model_fit", "std_scale"]

#: Bounds of a consistent NIS per measured channel [-].
NIS_LOW, NIS_HIGH = 0.5, 2.0
#: Least share of normalised innovations within ±2 [-] (95.4 % expected).
COVERAGE_LOW = 0.90
#: Largest magnitude of the innovations' lag-one autocorrelation [-].
WHITENESS = 0.5
#: Two-sided probability of the chi-square interval that widens the NIS bounds.
_CHI2_LEVEL = 0.999


def _nis_bounds(dof: int) -> tuple[float, float]:
    """NIS-per-channel bounds for a mean over ``dof`` squared normal variables."""
    from scipy.stats import chi2

    if dof < 1:
        return NIS_LOW, NIS_HIGH
    tail = 0.5 * (1.0 - _CHI2_LEVEL)
    return min(NIS_LOW, float(chi2.ppf(tail, dof)) / dof), max(NIS_HIGH, float(chi2.ppf(1.0 - tail, dof)) / dof)


def fit_statistics(z: np.ndarray, roles: tuple[str, ...], *, whole: bool = True) -> dict[str, Any]:
    """The model-fit statistics of normalised innovations ``z`` (channels × samples, NaN
    where missing) of the channels ``roles``; ``whole`` tests coverage and whiteness too.

    Returns
    -------
    dict
        ``nis`` (mean NIS per channel [-], 1 expected), ``nis_bounds``, ``samples`` (finite
        innovations), ``coverage`` (role to share within ±2σ), ``whiteness`` (role to the
        lag-one autocorrelation; with ``whole``), ``consistent`` (bool, or ``None``
        without innovations).
    """
    z = np.atleast_2d(z)
    finite = np.isfinite(z)
    n = int(finite.sum())
    if n == 0:
        return {"nis": None, "nis_bounds": None, "samples": 0, "coverage": {}, "consistent": None}
    z2 = np.where(finite, z, 0.0) ** 2
    nis = float(z2.sum() / n)
    lo, hi = _nis_bounds(n)
    coverage = {}
    whiteness = {}
    for role, zr in zip(roles, z):
        zr = zr[np.isfinite(zr)]
        coverage[role] = float(np.mean(np.abs(zr) <= 2.0)) if zr.size else None
        if whole:
            whiteness[role] = float(np.corrcoef(zr[:-1], zr[1:])[0, 1]) if zr.size > 2 and zr.std() > 0 else None
    ok = lo <= nis <= hi
    if whole:
        ok = ok and all(c is None or c >= COVERAGE_LOW for c in coverage.values()) \
            and all(w is None or abs(w) <= WHITENESS for w in whiteness.values())
    out: dict[str, Any] = {"nis": nis, "nis_bounds": [lo, hi], "samples": n, "coverage": coverage}
    if whole:
        out["whiteness"] = whiteness
    out["consistent"] = bool(ok)
    return out


def model_fit(t: np.ndarray, z: np.ndarray, roles: tuple[str, ...], windows: list[dict[str, Any]]) -> dict[str, Any]:
    """The ``model_fit`` entry of a summary: the whole log's statistics
    (:func:`fit_statistics`) and ``windows``, each window's (samples ``t_start <= t <
    t_end``, the last window's end included)."""
    doc = fit_statistics(z, roles)
    per = []
    for i, w in enumerate(windows):
        a = int(np.searchsorted(t, w["t_start"]))
        b = t.size if i == len(windows) - 1 else int(np.searchsorted(t, w["t_end"]))
        per.append(fit_statistics(z[:, a:b], roles, whole=False))
    doc["windows"] = per
    return doc


def std_scale(fit: dict[str, Any]) -> float:
    """The factor [-] that widens the estimates' standard deviations: ``sqrt(NIS)`` where the
    fit is inconsistent and the NIS above 1, else 1."""
    nis = fit.get("nis")
    if fit.get("consistent") is False and nis is not None and nis > 1.0:
        return float(np.sqrt(nis))
    return 1.0
