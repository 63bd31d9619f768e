"""The filter and smoother split over the cores, with overlaps the filter's own convergence proves.

Where the filter runs at its steady gain ``K`` (the median step, every measurement present)
its update is linear and time-invariant: two runs that differ only in their state at some
sample differ afterwards by ``e_j = F^j e_0`` with ``F = (I − K C) A`` (posterior to
posterior), whatever the data. The smoother's correction ``λ_k = G (λ_{k+1} + K ν_{k+1})``
likewise forgets a wrong ``λ`` at its start as ``G^j``. So the log is cut into as many
pieces as threads (:func:`threads`) at samples ``s`` inside long steady runs; each piece
after the first starts ``n`` samples before its cut at the steady covariance, from its
segment's prior mean, and each piece before the last runs ``m`` samples past its cut and
starts its smoother there with ``λ = 0``; ``n`` and ``m`` are the least step counts with
``maxₐ ‖Hₐ Fⁿ‖ · E_f`` and ``maxₐ ‖Hₐ Gᵐ‖ · E_s`` below :data:`FORGET_TOL` (:func:`forgetting`),
``E_f`` ten standard deviations of the wide prior in every state at once and ``E_s`` ten of
the steady filter's (the smoother's correction has covariance ``Pf − Ps``, below ``Pf``).
The pieces run on threads (the kernels release the GIL) and their interiors are stitched.

Checked, not assumed: a piece's start is right only where the whole-log filter is steady
over the overlap, so the piece before it (exact there) must have propagated no covariance
over ``[s − n, s + m)``, the piece itself none from its cut on, and the two pieces' filtered
and smoothed rows must agree within :data:`AGREE_TOL` around the cut; otherwise, or where
no cut lies in a long enough steady run (gaps, restarts, irregular steps, a short log), the
log is filtered and smoothed serially. Tested in tests/test_split.py; measured in
docs/performance.md ("Estimator").

Threads: ``DRILLSCOPE_THREADS`` if set, else the cores this process may use divided by the
local worker processes of a fleet (drillscope.pipeline.pool sets the variable in each
worker: ``--jobs 2`` on two cores gives each worker one thread, no oversubscription).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from ..errors import ParameterError
from .discretize import Discrete
from .kalman import (
    STEADY_TOL,
    FilterResult,
    Steady,
    _backward,
    _forward,
    finish_filter,
    kalman_filter,
    rts_smoother,
    segment_priors,
)

__all__ = [
    "AGREE_TOL",
    "FORGET_TOL",
    "MIN_PIECE",
    "THREADS_ENV",
    "cuts",
    "filter_and_smooth",
    "forgetting",
    "threads",
]

#: Environment variable giving the estimator's threads (a fleet's pool sets it per worker).
THREADS_ENV = "DRILLSCOPE_THREADS"
#: Largest effect [the rows' units] of a piece's wrong start on the stitched rows, a priori.
FORGET_TOL = 1e-12
#: Largest disagreement of two pieces around their cut, relative to ``1 + |row|``, a posteriori.
AGREE_TOL = 1e-11
#: Fewest samples per piece: below it the threads' start and the overlaps cost more than they save.
MIN_PIECE = 200_000
#: Samples around each cut on which the two pieces are compared.
CHECK = 64


def threads() -> int:
    """Threads for the estimator: ``DRILLSCOPE_THREADS``, else the cores this process may use.

    Raises
    ------
    ParameterError
        ``DRILLSCOPE_THREADS`` is not a whole number of at least 1.
    """
    given = os.environ.get(THREADS_ENV, "").strip()
    if given:
        if not given.isdigit() or int(given) < 1:
            raise ParameterError(f"{THREADS_ENV}={given!r} is impossible; set it to a whole number of threads, "
                                 "1 or more, or unset it to use the cores available.")
        return int(given)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def forgetting(F: np.ndarray, H: np.ndarray, bound: float, limit: int, tol: float = FORGET_TOL) -> int | None:
    """The least multiple of 16 steps ``n`` with ``maxₐ ‖Hₐ Fⁿ‖₂ · bound < tol`` (``None``
    beyond ``limit``): an initial error of norm ``bound`` is forgotten below ``tol`` in every
    row of ``H`` after ``n`` steps of ``e ← F e`` (the norm, not the largest eigenvalue alone,
    so a non-normal ``F`` is bounded too)."""
    step = np.linalg.matrix_power(F, 16)
    M = np.array(H, dtype=np.float64)
    n = 0
    while n <= limit:
        if float(np.linalg.norm(M, axis=1).max()) * bound < tol:
            return n
        M = M @ step
        n += 16
    return None


def cuts(good: np.ndarray, pieces: int, before: int, after: int) -> list[int]:
    """Cut samples, one per target ``i·N/pieces`` (``0 < i < pieces``), each the nearest ``s``
    with ``good`` true over ``[s − before, s + after)``; targets without one are dropped.

    ``good`` marks samples at the median step with every measurement present."""
    N = good.size
    bad = np.concatenate(([-1], np.flatnonzero(~good), [N]))
    lo, hi = bad[:-1] + 1 + before, bad[1:] - after  # s in [lo, hi] for each good run
    keep = hi >= lo
    lo, hi = lo[keep], hi[keep]
    found: list[int] = []
    for i in range(1, pieces):
        target = i * N // pieces
        if lo.size == 0:
            break
        nearest = np.clip(target, lo, hi)
        s = int(nearest[np.argmin(np.abs(nearest - target))])
        if (not found or s > found[-1]) and 0 < s < N:
            found.append(s)
    return found


@dataclass
class _Piece:
    """One piece: samples ``lo:hi`` run, ``a:b`` kept (log indices)."""

    lo: int
    hi: int
    a: int
    b: int
    result: FilterResult | None = None
    first: np.ndarray | None = None  # the filtered rows over [a, a + CHECK) and [b, b + CHECK), compared
    after: np.ndarray | None = None  # with the neighbours' (copied before smoothing)


def filter_and_smooth(y: np.ndarray, u: np.ndarray, classes: np.ndarray, disc: Discrete, idx: np.ndarray,
                      R: np.ndarray, X0: np.ndarray, P0: np.ndarray, steady: Steady, H: np.ndarray,
                      smoother: bool = True, pieces: int | None = None) -> tuple[FilterResult, np.ndarray, int]:
    """:func:`~drillscope.estimation.kalman.kalman_filter` then, with ``smoother``,
    :func:`~drillscope.estimation.kalman.rts_smoother`, split over ``pieces`` threads where
    the module notes' proof holds (default :func:`threads`).

    Parameters are :func:`~drillscope.estimation.kalman.kalman_filter`'s.

    Returns
    -------
    result : FilterResult
        ``mean`` and ``var`` smoothed with ``smoother``, filtered without.
    filtered : ndarray, shape (N,)
        The filtered first row of ``H`` [its unit].
    pieces : int
        The pieces run (1: serially).
    """
    H = np.ascontiguousarray(H, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    u = np.ascontiguousarray(u, dtype=np.float64)
    idx = np.asarray(idx, dtype=np.int64)
    R = np.asarray(R, dtype=np.float64)
    N = y.shape[0]
    want = threads() if pieces is None else pieces
    plan = (_plan(y, classes, disc.Ad[0], steady, idx, P0, H, want, smoother)
            if want > 1 and N >= 2 * MIN_PIECE else None)
    if plan is not None:
        done = _split(y, u, classes, disc, idx, R, X0, P0, steady, H, smoother, plan)
        if done is not None:
            return done[0], done[1], len(plan)
    return (*_serial(y, u, classes, disc, idx, R, X0, P0, steady, H, smoother), 1)


def _serial(y: np.ndarray, u: np.ndarray, classes: np.ndarray, disc: Discrete, idx: np.ndarray, R: np.ndarray,
            X0: np.ndarray, P0: np.ndarray, steady: Steady, H: np.ndarray,
            smoother: bool) -> tuple[FilterResult, np.ndarray]:
    result = kalman_filter(y, u, classes, disc, idx, R, X0, P0, steady, H, variances=not smoother)
    filtered = result.mean[0].copy()
    if smoother:
        rts_smoother(result, classes, disc, steady, H)
    return result, filtered


def _plan(y: np.ndarray, classes: np.ndarray, A: np.ndarray, steady: Steady, idx: np.ndarray, P0: np.ndarray,
          H: np.ndarray, want: int, smoother: bool) -> list[_Piece] | None:
    """The pieces (module notes), or ``None`` where the log cannot be split."""
    N, n = y.shape[0], A.shape[0]
    want = min(want, N // MIN_PIECE)
    if want < 2:
        return None
    F = (np.eye(n) - steady.K @ np.eye(n)[idx]) @ A
    limit = N // (4 * want)  # longer overlaps would cost more than the split saves
    before = forgetting(F, H, 10.0 * float(np.sqrt(np.trace(P0))), limit)
    after = forgetting(steady.G, H, 10.0 * float(np.sqrt(np.trace(steady.Pf))), limit) if smoother else 0
    if before is None or after is None:
        return None
    before, after = max(before, CHECK), max(after, CHECK)
    good = classes == 0
    good &= np.isfinite(y).all(axis=1)
    # the whole-log filter must be steady from one overlap before the piece's start: one more
    # overlap of steady samples before it (checked afterwards on the piece before)
    at = cuts(good, want, 2 * before + 1, after + 1)
    if not at:
        return None
    edges = [0, *at, N]
    return [_Piece(lo=edges[i] - before if i else 0, hi=edges[i + 1] + after if i + 2 < len(edges) else N,
                   a=edges[i], b=edges[i + 1]) for i in range(len(edges) - 1)]


def _split(y: np.ndarray, u: np.ndarray, classes: np.ndarray, disc: Discrete, idx: np.ndarray, R: np.ndarray,
           X0: np.ndarray, P0: np.ndarray, steady: Steady, H: np.ndarray, smoother: bool,
           plan: list[_Piece]) -> tuple[FilterResult, np.ndarray] | None:
    """Run the pieces on threads and stitch them; ``None`` where a check fails (module notes)."""
    N, m, nh = y.shape[0], y.shape[1], H.shape[0]
    mean, var = np.empty((nh, N)), np.empty((nh, N))
    innovation, normalized = np.zeros((m, N)), np.full((m, N), np.nan)
    filtered = np.empty(N)
    starts = np.flatnonzero(classes < 0)

    def run(piece: _Piece, first: bool) -> None:
        lo, hi = piece.lo, piece.hi
        if first:  # into the log's arrays, whose samples from hi on it leaves alone
            hf, vf, nu, z = mean, var, innovation, normalized
            cls, x0, p0 = classes[:hi], X0, segment_priors(P0, X0.shape[0])
        else:
            hf, vf = np.empty((nh, hi - lo)), np.empty((nh, hi - lo))
            nu, z = np.zeros((m, hi - lo)), np.full((m, hi - lo), np.nan)
            cls = classes[lo:hi].copy()
            cls[0] = -1  # a start at the steady prior covariance, from the segment's prior mean
            seg = int(np.searchsorted(starts, lo, "right")) - 1
            inner = int(np.count_nonzero((starts > lo) & (starts < hi)))
            x0 = np.ascontiguousarray(X0[seg: seg + 1 + inner])
            p0 = segment_priors(P0, 1 + inner)
            p0[0] = steady.Pp
        out = _forward(y[lo:hi], u[lo:hi], cls, disc.Ad, disc.Bd, disc.Qd, idx, R, x0, p0, steady.K, steady.Pp,
                       steady.Pf, H, STEADY_TOL, hf, vf, nu, z)
        piece.result = FilterResult(hf, vf, nu, z, *out)
        filtered[piece.a:piece.b] = hf[0, piece.a - lo:piece.b - lo]
        piece.first = hf[:, piece.a - lo:piece.a + CHECK - lo].copy()
        piece.after = hf[:, piece.b - lo:min(piece.b + CHECK, hi) - lo].copy()
        if smoother:
            _backward(hf, vf, nu, cls, disc.Ad, disc.Qd, piece.result.slot, piece.result.covariance,
                      piece.result.update, steady.K, steady.Pf, steady.Pp, steady.G, steady.Ps, H, STEADY_TOL)

    with ThreadPoolExecutor(max_workers=len(plan)) as pool:
        for future in [pool.submit(run, piece, i == 0) for i, piece in enumerate(plan)]:
            future.result()
    if not all(_agree(left, right, smoother) for left, right in pairwise(plan)):
        return None
    slots, covariance, update, stored = [], [], [], 0
    for i, piece in enumerate(plan):
        r = piece.result
        assert r is not None
        a, b = piece.a - piece.lo, piece.b - piece.lo
        if i:
            for whole, part in ((mean, r.mean), (var, r.var), (innovation, r.innovation), (normalized, r.normalized)):
                whole[:, piece.a:piece.b] = part[:, a:b]
        kept = r.slot[a:b]
        rows = kept[kept >= 0]
        renumbered = np.full(kept.size, -1, np.int64)
        renumbered[kept >= 0] = stored + np.arange(rows.size)
        slots.append(renumbered)
        covariance.append(r.covariance[rows])
        update.append(r.update[rows])
        stored += rows.size
    result = FilterResult(mean, var, innovation, normalized, np.concatenate(slots), np.concatenate(covariance),
                          np.concatenate(update))
    finish_filter(result, idx, R, steady, H, variances=not smoother)
    return result, filtered


def _agree(left: _Piece, right: _Piece, smoother: bool) -> bool:
    """Whether the piece ``right`` started right (module notes): the whole-log filter (exact in
    ``left``) steady over ``right``'s overlap, ``right`` steady from its cut over ``left``'s,
    and both pieces' filtered (and smoothed) rows equal around the cut."""
    lr, rr = left.result, right.result
    assert lr is not None and rr is not None and left.after is not None and right.first is not None
    s = right.a
    if (lr.slot[right.lo - 1 - left.lo:left.hi - left.lo] >= 0).any() \
            or (rr.slot[s - right.lo:left.hi - right.lo] >= 0).any():
        return False
    pairs = [(left.after, right.first)]
    if smoother:
        pairs.append((lr.mean[:, s - CHECK - left.lo:s + CHECK - left.lo],
                      rr.mean[:, s - CHECK - right.lo:s + CHECK - right.lo]))
    for one, two in pairs:
        scale = 1.0 + np.maximum(np.abs(one), np.abs(two)).max(axis=1, keepdims=True)
        if not (np.abs(one - two) <= AGREE_TOL * scale).all():
            return False
    return True
