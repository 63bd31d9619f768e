"""Model-fit check: does the string model explain the log?

Where the model and its noise levels are right, the Kalman filter's normalised sequential
innovations (:attr:`drillscope.estimation.estimator.Estimates.innovations`) are independent standard
normal variables. Three statistics test that, over the whole log and per window:

* the normalised innovation squared (NIS) per measured channel, ``mean(z²)``: 1 where the
  model fits, far above where the string or the noise levels are wrong (the prediction
  misses the measurements), below where the noise levels are too high;
* the coverage of the measurement residuals: the share of ``|z| ≤ 2``, 95.4 % for a normal
  variable;
* whiteness: the lag-one autocorrelation of ``z``, 0 for independent innovations.

The NIS itself is reported but not tested: a few spikes (which the reader flags and keeps)
raise it a hundredfold on a log the model fits, while the coverage and the whiteness barely
move. Its robust form is tested: the mean of ``z²`` over the central :data:`ROBUST_SHARE`
of the innovations (the largest ``|z|`` left out), which spikes cannot raise, must not
exceed :data:`ROBUST_NIS_HIGH`; a prediction that misses every sample by a few standard
deviations (a string or a torque channel that do not fit the log) fails it even where the
coverage, inflated by the spikes' share of the variance, passes.
Measured (docs/model.md "Model fit"): on the simulated sample logs the NIS per
channel is 0.87 to 1.00, the coverage 94 to 97 % and the lag-one autocorrelation at most
0.24 in magnitude (0.54 on the validation sweep's 1 Hz case, whose bands are wide: NIS
0.5, coverage 100 %); on the real rig export (1 Hz, the paper's string) they are 75, 76 %
and −0.89. A fit is consistent when no channel's coverage is below :data:`COVERAGE_LOW`, no channel's
robust NIS is above :data:`ROBUST_NIS_HIGH`
(lowered to the binomial 99.9 % interval where there are few samples) and, over the whole
log, the autocorrelation is at most :data:`WHITENESS` in magnitude (a window's is too
noisy to test). Bands wider than the innovations need (coverage above
:data:`COVERAGE_HIGH`) are reported as ``conservative``, not as a misfit: they claim too
little, not too much.

Where the fit is inconsistent, the estimates' standard deviations are widened by
``sqrt(NIS)`` (:func:`std_scale`) so that their ±2σ bands are not narrower than the
innovations show.

The bands are calibrated from the innovations too (:func:`band_scale`): the bit speed's
error lives at time scales of the string's torsion (a fraction of its first natural period
and longer), where a sample's innovation is mostly sensor noise at high rates and tells
nothing of it. Sums of the normalised innovations over blocks of :data:`BAND_BLOCK`
natural periods, divided by the root of the block length, are standard normal where the
model's prediction errors at those time scales are what it claims; their mean square is
the long-run variance of the innovations, and its root scales the reported standard
deviations: above 1 where a dynamic the model leaves out (a friction jump ringing through
a lightly damped string) makes the prediction miss coherently for many samples, below 1
where the friction random walk claims more wander than the bit shows (smooth drilling).
The upper one-sided :data:`BAND_LEVEL` confidence bound of that variance is used, so a short
log is not narrowed by chance. Measured on the validation sweep (docs/model.md, 12).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np

__all__ = ["window_fits", "ROBUST_SHARE", "ROBUST_NIS_HIGH", "NORMAL_COVERAGE", "COVERAGE_LOW", "COVERAGE_HIGH",
           "WHITENESS", "FitSums", "fit_statistics", "model_fit",
           "window_slices", "std_scale", "band_scale", "band_block", "BAND_BLOCK", "BAND_MIN_SAMPLES",
           "BAND_MIN_BLOCKS",
           "BAND_LEVEL", "applied_scale"]

#: Expected share of a normal variable within ±2 standard deviations [-].
NORMAL_COVERAGE = 0.9545
#: Least coverage of the measurement residuals of a consistent fit [-], lowered to the
#: binomial 99.9 % interval where there are few samples; above :data:`COVERAGE_HIGH` the
#: bands are wider than the innovations (reported as ``conservative``, not a misfit).
COVERAGE_LOW, COVERAGE_HIGH = 0.90, 0.99
#: Share of the innovations, the smallest in magnitude, that the robust NIS is the mean
#: square of [-]: the largest 1 % (spikes, a flagged outlier's run) left out.
ROBUST_SHARE = 0.99
#: Largest robust NIS of a consistent fit [-]. For standard normal innovations it is 0.92
#: (their central 99 %); on the simulated sample logs 0.80 to 0.96 (docs/model.md, 19); a
#: prediction that misses by 2σ on every sample gives 4 or more.
ROBUST_NIS_HIGH = 4.0
#: Bins of ``|z|`` the robust NIS is summed in: 0.02 wide up to 40 (and one beyond).
_BIN, _BINS = 0.02, 2000
#: Largest magnitude of the innovations' lag-one autocorrelation [-].
WHITENESS = 0.75
#: Two-sided probability of the intervals that widen the bounds for few samples.
_LEVEL = 0.999
#: Length of the innovation blocks of :func:`band_scale` [natural periods]: 1.36 s for the
#: paper's string (13.6 s), short against a stick-slip cycle, long against a sample at 10 Hz
#: and faster.
BAND_BLOCK = 0.1
#: Fewest samples in a block of :func:`band_scale`: below (a log sampled at 3 Hz or slower
#: for the paper's string) a block's sum is its few samples' sensor noise, and the bands are
#: left as the model gives them (scale 1).
BAND_MIN_SAMPLES = 5
#: Fewest blocks :func:`band_scale` estimates a variance from (a chi-square of 20 degrees of
#: freedom: about ±30 % on the variance at one standard deviation).
BAND_MIN_BLOCKS = 20
#: Confidence level of the upper bound of the long-run variance that :func:`band_scale` uses:
#: chosen on the validation sweep and the presets from 0.5, 0.8 and 0.95 as the one with the
#: most even margins to 85 and 99 % coverage (docs/model.md, 12).
BAND_LEVEL = 0.8


#: Samples from which the binomial interval lies inside [:data:`COVERAGE_LOW`,
#: :data:`COVERAGE_HIGH`], so that the bounds are those two without summing ``n``
#: probabilities: by Hoeffding's inequality a share of ``n`` draws is more than e = 0.03 from
#: :data:`NORMAL_COVERAGE` with probability at most exp(-2 n e²) = 1.5e-8 at n = 10 000, far
#: below the interval's tails (5e-4), so the interval lies within 0.9545 ± (0.03 + 1/n).
WIDE_SAMPLES = 10_000


def _coverage_bounds(n: int) -> tuple[float, float]:
    """Coverage bounds for ``n`` samples (:data:`COVERAGE_LOW`, :data:`COVERAGE_HIGH`, or the
    binomial interval of :data:`NORMAL_COVERAGE` where wider)."""
    if n < 1:
        return 0.0, 1.0
    if n >= WIDE_SAMPLES:
        return COVERAGE_LOW, COVERAGE_HIGH
    lo, hi = binomial_interval(n, NORMAL_COVERAGE, _LEVEL)
    return min(COVERAGE_LOW, lo / n), max(COVERAGE_HIGH, hi / n)


@lru_cache(maxsize=1024)
def binomial_interval(n: int, p: float, level: float) -> tuple[int, int]:
    """The central ``level`` interval of a binomial count of ``n`` draws of probability ``p``:
    scipy's ``binom.ppf([tail, 1 - tail], n, p)`` with ``tail = (1 - level) / 2`` (the least
    count whose lower tail reaches ``tail``, and the least whose upper tail beyond it is at
    most ``tail``), from the probabilities summed in log space (scipy.stats takes about 1 s
    to import; tests/test_startup.py checks the two agree)."""
    tail = 0.5 * (1.0 - level)
    k = np.arange(n)
    steps = np.log(n - k) - np.log(k + 1.0) + (math.log(p) - math.log1p(-p))
    pmf = np.exp(n * math.log1p(-p) + np.concatenate(([0.0], np.cumsum(steps))))
    lower = np.cumsum(pmf)
    upper = np.concatenate((np.cumsum(pmf[::-1])[::-1][1:], [0.0]))  # P(X > k)
    return int(np.searchsorted(lower, tail * lower[-1])), int(np.argmax(upper <= tail * lower[-1]))


class FitSums:
    """Running sums of normalised innovations, channel by channel, for logs given in pieces:
    count, sum of squares, count within ±2, and the sums of consecutive finite pairs for the
    lag-one autocorrelation (the last finite value is carried to the next piece)."""

    def __init__(self, roles: tuple[str, ...], block: int = 0) -> None:
        self.roles = tuple(roles)
        m = len(self.roles)
        self.n, self.z2, self.inside = np.zeros(m), np.zeros(m), np.zeros(m)
        self.pairs = np.zeros((m, 6))  # count, Σx, Σy, Σx², Σy², Σxy
        self.last = np.full(m, np.nan)
        # band_scale's blocks of ``block`` finite samples: their count and the sum of their
        # squared sums over √block, and the samples of the block not yet full
        self.block = int(block)
        self.blocks, self.block_squares = np.zeros(m), np.zeros(m)
        self.rest: list[np.ndarray] = [np.zeros(0) for _ in range(m)]
        # the robust NIS: count and sum of z² per bin of |z| (the last bin holds all beyond)
        self.bins, self.bin_squares = np.zeros((m, _BINS + 1)), np.zeros((m, _BINS + 1))

    def add(self, z: np.ndarray) -> "FitSums":
        """The next samples ``z`` (channels × samples, NaN where missing)."""
        for r, zr in enumerate(np.atleast_2d(z)):
            zr = zr[np.isfinite(zr)]
            if not zr.size:
                continue
            self.n[r] += zr.size
            self.z2[r] += float(zr @ zr)
            self.inside[r] += int(np.count_nonzero(np.abs(zr) <= 2.0))
            idx = np.minimum((np.abs(zr) / _BIN).astype(np.int64), _BINS)
            self.bins[r] += np.bincount(idx, minlength=_BINS + 1)
            self.bin_squares[r] += np.bincount(idx, weights=zr * zr, minlength=_BINS + 1)
            x = np.concatenate([self.last[r:r + 1][np.isfinite(self.last[r:r + 1])], zr[:-1]])
            y = zr[zr.size - x.size:]
            self.pairs[r] += (x.size, x.sum(), y.sum(), x @ x, y @ y, x @ y)
            self.last[r] = zr[-1]
            if self.block > 0:
                zb = np.concatenate([self.rest[r], zr])
                k = zb.size // self.block
                sums = zb[: k * self.block].reshape(k, self.block).sum(axis=1) / np.sqrt(self.block)
                self.blocks[r] += k
                self.block_squares[r] += float(sums @ sums)
                self.rest[r] = zb[k * self.block:]
        return self

    def band_scale(self) -> float:
        """:func:`band_scale` of the samples added (with ``block`` from :func:`band_block`)."""
        from scipy.special import gammaincinv  # chi2.ppf(p, k) is 2·gammaincinv(k/2, p); scipy.stats imports slowly

        if self.block < BAND_MIN_SAMPLES:
            return 1.0
        worst = max((q / (2.0 * float(gammaincinv(k / 2.0, 1.0 - BAND_LEVEL)))
                     for q, k in zip(self.block_squares, self.blocks) if k >= BAND_MIN_BLOCKS), default=0.0)
        return float(np.sqrt(worst)) if worst > 0 else 1.0

    def robust_nis(self) -> dict[str, float | None]:
        """Each channel's mean ``z²`` over the :data:`ROBUST_SHARE` of its innovations
        smallest in magnitude [-] (``None`` without innovations); the bin where the share
        ends is taken pro rata."""
        out: dict[str, float | None] = {}
        for role, counts, squares in zip(self.roles, self.bins, self.bin_squares):
            n = counts.sum()
            if n == 0:
                out[role] = None
                continue
            keep = ROBUST_SHARE * n
            cum = np.cumsum(counts)
            k = int(np.searchsorted(cum, keep))
            before = cum[k - 1] if k > 0 else 0.0
            part = (keep - before) / counts[k] if counts[k] > 0 else 0.0
            out[role] = float((squares[:k].sum() + part * squares[k]) / keep)
        return out

    def statistics(self, whole: bool = True) -> dict[str, Any]:
        """The figures (:func:`fit_statistics`)."""
        n = int(self.n.sum())
        if n == 0:
            return {"nis": None, "samples": 0, "coverage": {}, "consistent": None}
        coverage = {role: float(c / k) if k else None for role, c, k in zip(self.roles, self.inside, self.n)}
        ok, conservative = True, True
        for role, k in zip(self.roles, self.n):
            lo, hi = _coverage_bounds(int(k))
            ok = ok and (coverage[role] is None or lo <= coverage[role])
            conservative = conservative and coverage[role] is not None and coverage[role] > hi
        robust = self.robust_nis()
        ok = ok and all(v is None or v <= ROBUST_NIS_HIGH for v in robust.values())
        out: dict[str, Any] = {"nis": float(self.z2.sum() / n), "samples": n, "coverage": coverage,
                               "robust_nis": robust, "conservative": conservative}
        if whole:
            whiteness = {}
            for role, (k, sx, sy, sxx, syy, sxy) in zip(self.roles, self.pairs):
                vx, vy = sxx / k - (sx / k) ** 2 if k else 0.0, syy / k - (sy / k) ** 2 if k else 0.0
                whiteness[role] = (float((sxy / k - sx * sy / k**2) / np.sqrt(vx * vy))
                                   if k > 1 and vx > 0 and vy > 0 else None)
            out["whiteness"] = whiteness
            ok = ok and all(w is None or abs(w) <= WHITENESS for w in whiteness.values())
        out["consistent"] = bool(ok)
        return out


def fit_statistics(z: np.ndarray, roles: tuple[str, ...], *, whole: bool = True) -> dict[str, Any]:
    """The model-fit statistics of normalised innovations ``z`` (channels × samples, NaN
    where missing) of the channels ``roles``; ``whole`` adds whiteness.

    Returns
    -------
    dict
        ``nis`` (mean NIS per channel [-], 1 expected), ``samples`` (finite innovations),
        ``coverage`` (role to the share within ±2σ [-]), ``robust_nis`` (role to the mean
        ``z²`` of the central :data:`ROBUST_SHARE` [-]), ``conservative`` (every coverage
        above its upper bound: the bands are wider than they need be), ``whiteness`` (role to the lag-one
        autocorrelation [-]; with ``whole``), ``consistent`` (bool, or ``None`` without
        innovations): no coverage below its lower bound, no robust NIS above
        :data:`ROBUST_NIS_HIGH` and, with ``whole``, every
        whiteness within :data:`WHITENESS`.
    """
    return FitSums(roles).add(z).statistics(whole)


def window_slices(t: np.ndarray, windows: list[dict[str, Any]], last: bool) -> list[slice]:
    """The samples ``t_start <= t < t_end`` of each window (``last``: the final window of
    the log, which takes its end sample too)."""
    out = []
    for i, w in enumerate(windows):
        a = int(np.searchsorted(t, w["t_start"]))
        b = t.size if last and i == len(windows) - 1 else int(np.searchsorted(t, w["t_end"]))
        out.append(slice(a, b))
    return out


def model_fit(t: np.ndarray, z: np.ndarray, roles: tuple[str, ...], windows: list[dict[str, Any]]) -> dict[str, Any]:
    """The ``model_fit`` entry of a summary: the whole log's statistics
    (:func:`fit_statistics`) and ``windows``, each window's (:func:`window_fits`)."""
    doc = fit_statistics(z, roles)
    doc["windows"] = window_fits(t, z, roles, windows)
    return doc


def window_fits(t: np.ndarray, z: np.ndarray, roles: tuple[str, ...], windows: list[dict[str, Any]],
                last: bool = True) -> list[dict[str, Any]]:
    """Each window's :func:`fit_statistics` (without whiteness) of the normalised
    innovations ``z`` (channels × samples) at times ``t`` [s] (``last``: the windows end
    the log, :func:`window_slices`), all windows at once: sums per window by ``bincount``,
    and the robust NIS from each window's innovations sorted by magnitude (the exact mean
    ``z²`` of the smallest :data:`ROBUST_SHARE`, the last one pro rata, where the whole
    log's, streamed, takes it from bins of |z|). A month's 100,000 windows in a second,
    where one call per window took 20 s (issue 26)."""
    count = len(windows)
    if not count:
        return []
    a = np.searchsorted(t, [w["t_start"] for w in windows])
    b = np.searchsorted(t, [w["t_end"] for w in windows])
    if last:
        b[-1] = t.size
    z = np.atleast_2d(z)
    m = len(roles)
    n, z2, inside, robust = (np.zeros((m, count)) for _ in range(4))
    index = np.arange(t.size)
    wid = np.searchsorted(a, index, side="right") - 1
    within = (wid >= 0) & (index < b[np.maximum(wid, 0)])
    for r in range(m):
        sel = within & np.isfinite(z[r])
        zs, ws = z[r][sel], wid[sel]
        sq = zs * zs
        n[r] = np.bincount(ws, minlength=count)
        z2[r] = np.bincount(ws, weights=sq, minlength=count)
        inside[r] = np.bincount(ws, weights=(np.abs(zs) <= 2.0).astype(float), minlength=count)
        if not zs.size:
            continue
        ordered = sq[np.lexsort((np.abs(zs), ws))]
        cum = np.concatenate([[0.0], np.cumsum(ordered)])
        start = np.concatenate([[0], np.cumsum(n[r])[:-1]]).astype(np.int64)
        keep = ROBUST_SHARE * n[r]
        k = np.floor(keep).astype(np.int64)
        nxt = ordered[np.minimum(start + k, ordered.size - 1)]
        with np.errstate(invalid="ignore", divide="ignore"):
            robust[r] = np.where(n[r] > 0, (cum[start + k] - cum[start] + (keep - k) * nxt) / keep, np.nan)
    return [_window_figures(roles, n[:, i], z2[:, i], inside[:, i], robust[:, i]) for i in range(count)]


def _window_figures(roles: tuple[str, ...], n: np.ndarray, z2: np.ndarray, inside: np.ndarray,
                    robust: np.ndarray) -> dict[str, Any]:
    """One window's figures (:meth:`FitSums.statistics` without whiteness) from its counts,
    sums of ``z²``, samples within ±2σ and robust NIS per channel."""
    total = int(n.sum())
    if total == 0:
        return {"nis": None, "samples": 0, "coverage": {}, "consistent": None}
    coverage = {role: float(c / k) if k else None for role, c, k in zip(roles, inside, n)}
    ok, conservative = True, True
    for role, k in zip(roles, n):
        lo, hi = _coverage_bounds(int(k))
        ok = ok and (coverage[role] is None or lo <= coverage[role])
        conservative = conservative and coverage[role] is not None and coverage[role] > hi
    nis = {role: float(v) if k else None for role, v, k in zip(roles, robust, n)}
    ok = ok and all(v is None or v <= ROBUST_NIS_HIGH for v in nis.values())
    return {"nis": float(z2.sum() / total), "samples": total, "coverage": coverage, "robust_nis": nis,
            "conservative": conservative, "consistent": bool(ok)}


def std_scale(fit: dict[str, Any]) -> float:
    """The factor [-] that widens the estimates' standard deviations: ``sqrt(NIS)`` where the
    fit is inconsistent and the NIS above 1, else 1."""
    nis = fit.get("nis")
    if fit.get("consistent") is False and nis is not None and nis > 1.0:
        return float(np.sqrt(nis))
    return 1.0


def band_block(step: float, natural_period: float) -> int:
    """Samples [-] in a block of :func:`band_scale`: :data:`BAND_BLOCK` ``natural_period``
    [s] of samples every ``step`` [s] (0 where either is unknown)."""
    if not (step > 0 and natural_period > 0 and np.isfinite(natural_period)):
        return 0
    return round(BAND_BLOCK * natural_period / step)


def band_scale(z: np.ndarray, step: float, natural_period: float) -> float:
    """The factor [-] that calibrates the estimates' standard deviations (module notes):
    the root of the upper :data:`BAND_LEVEL` confidence bound of the long-run variance of the
    normalised innovations ``z`` (channels × samples, NaN where missing, left out; the
    largest over the channels), from sums over blocks of :func:`band_block` samples every
    ``step`` [s]; 1 where a block holds fewer than :data:`BAND_MIN_SAMPLES` samples or every
    channel fewer than :data:`BAND_MIN_BLOCKS` blocks."""
    z = np.atleast_2d(z)
    return FitSums(tuple(str(r) for r in range(z.shape[0])), band_block(step, natural_period)).add(z).band_scale()


def applied_scale(fit: dict[str, Any]) -> float:
    """The factor [-] the reported standard deviations are multiplied by: the calibration
    ``band_scale``, or where the fit is inconsistent ``std_scale`` if that is larger (the
    bands are then at least as wide as the innovations' spread)."""
    calibration = float(fit.get("band_scale", 1.0))
    return max(calibration, std_scale(fit)) if fit.get("consistent") is False else calibration
