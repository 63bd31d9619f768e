"""Time stamps of field CSV exports: one date-time column, or a date column and a time-of-day
column (EDR exports: ``YYYY/MM/DD`` and ``HH:MM:SS``, or ``Date`` and ``Time``), with or
without a time zone.

Reading is in two steps, so that a file read whole and a file read in blocks give the same
stamps to the bit: :func:`plan_stamps` decides, once for the whole file, how its stamps
are read (the date order, the format of a date-time column, the zone), and
:func:`block_stamps` applies that plan to any block of rows, each row on its own;
:func:`parse_stamps` is the two over one block, the whole column.

A date column and a time column are parsed each over its distinct values only (a month at
1 s holds 30 dates and 86,400 times of day among 2.6 million rows), then added; a time of
day written ``HH:MM:SS`` (with a fraction or not) is parsed with that explicit format,
vectorised, any other spelling as pandas reads a time delta or a clock time. The date's
order (year first, month first, day first) is the one format that reads every distinct
date of the file; where month-first and day-first both do (no day above 12), the header's
name decides (``DD/MM/YYYY``), else month first, as North American EDR exports write, and
the log's warnings say so. A date-time column is parsed in the format of its first stamp
(stamps in another spelling each as pandas reads it). Stamps with an offset (``Z``,
``+02:00``) are converted to UTC; naive ones are read in the zone the time column's unit
names (``Time (UTC-06:00)``, ``(CST)``, ``(America/Denver)``, or ``--map
time=COLUMN:ZONE``), else as UTC, and the warnings say so. Stamps outside what a
nanosecond time base holds (1677-09-21 to 2262-04-11) are read as missing and counted.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from datetime import timedelta, timezone, tzinfo
from typing import Any

import numpy as np

__all__ = ["SAMPLE", "StampPlan", "Stamps", "block_stamps", "distinct", "holds_dates", "parse_stamps", "plan_stamps",
           "sample_complete", "stamp_notes", "zone_of"]

#: The int64 of a missing datetime64 value.
NAT = np.iinfo(np.int64).min
_DATE_FORMATS = ("%Y/%m/%d", "%Y-%m-%d", "%Y.%m.%d", "%Y%m%d", "%m/%d/%Y", "%d/%m/%Y", "%m-%d-%Y", "%d-%m-%Y",
                 "%d.%m.%Y", "%m/%d/%y", "%d/%m/%y", "%d-%b-%Y", "%d %b %Y", "%b %d %Y", "%d-%b-%y")
_DAY_FIRST = {"%d/%m/%Y": "%m/%d/%Y", "%d-%m-%Y": "%m-%d-%Y", "%d/%m/%y": "%m/%d/%y"}
_OFFSET = re.compile(r"(Z|[+-]\d\d:?\d\d|\b(UTC|GMT))\s*$", re.IGNORECASE)
#: Zone abbreviations of North American and European rigs, as fixed offsets [h].
_ABBREVIATIONS = {"UTC": 0, "GMT": 0, "Z": 0, "CST": -6, "CDT": -5, "MST": -7, "MDT": -6, "PST": -8, "PDT": -7,
                  "EST": -5, "EDT": -4, "AKST": -9, "AKDT": -8, "HST": -10, "AST": -4, "NST": -3.5, "CET": 1,
                  "CEST": 2, "WET": 0, "WEST": 1, "EET": 2, "EEST": 3}


#: Cells pandas passes over as missing when it infers a format from a column's first stamp.
_NAT_TEXT = frozenset({"NaT", "nat", "NAT", "nan", "NaN", "NAN"})
#: A time of day as EDR exports write it, ``HH:MM:SS`` with a fraction of up to nine digits
#: or none: parsed with that explicit format (:func:`_times_of_day`).
_CLOCK = r"(?:[01]\d|2[0-3]):[0-5]\d:[0-5]\d(?:\.\d{1,9})?"
#: Non-empty cells of a time column a plan looks at to tell its layout (:func:`plan_stamps`).
SAMPLE = 20
#: The range of time stamps a nanosecond datetime64 holds (1677-09-21 to 2262-04-11), as
#: microseconds since the epoch; stamps beyond it (which pandas 3 parses at microseconds)
#: would wrap silently in a conversion to nanoseconds, so they are read as missing and counted.
_NS_RANGE_US = (-9_223_372_036_854_775, 9_223_372_036_854_775)
_NS_RANGE = (_NS_RANGE_US[0] * 1000, _NS_RANGE_US[1] * 1000)
#: One day [ns]: naive stamps closer than this to the range's ends are not moved to UTC
#: (the shift could leave the range) but read as missing, outside.
_DAY_NS = 86_400 * 10**9


@dataclass
class Stamps:
    """Parsed time stamps.

    Attributes
    ----------
    ns : ndarray of int64
        Nanoseconds since 1970-01-01 UTC per row, :data:`NAT` where unreadable.
    bad : ndarray of bool
        Rows with text that is not a time stamp (empty cells are not bad, only missing).
    zone : str
        The zone the stamps were read in (``UTC``, ``UTC-06:00``, ``America/Denver``, or
        ``offset in the stamps``).
    outside : ndarray of bool
        The bad rows whose stamp (or date) reads but lies outside 1677-09-21 to 2262-04-11.
    beyond : int
        Of those, the rows counted as stamps outside (:func:`stamp_notes`); a date outside
        is counted once for the file, by its plan.
    notes : list of str
        Warnings for the log: naive stamps read as UTC, a month-first guess (filled by
        :func:`parse_stamps`; :func:`block_stamps` leaves it empty).
    """

    ns: np.ndarray
    bad: np.ndarray
    zone: str
    outside: np.ndarray
    beyond: int = 0
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class StampPlan:
    """How a file's time stamps are read: decided once for the whole file
    (:func:`plan_stamps`), then the same for every block of it (:func:`block_stamps`).

    Attributes
    ----------
    tz : tzinfo or None
        The zone naive stamps are read in; ``None``: UTC, and the notes say so.
    zone : str
        Its name, as :attr:`Stamps.zone`.
    aware : bool
        The stamps carry an offset (converted to UTC; ``tz`` is not applied).
    dates : pandas.Index or None
        With a date column: its distinct cells [text], in the order they first appear.
    midnights : ndarray of int64 or None
        Midnight of each of ``dates`` [ns since the epoch, naive], :data:`NAT` where none reads.
    date_outside : ndarray of bool or None
        Which of ``dates`` read but lie outside 1677-09-21 to 2262-04-11.
    form : str
        A date-time column's pandas format, that of its first stamp (``mixed``: none found,
        each stamp as pandas reads it).
    notes : tuple of str
        The decision's warnings: a month-first guess, dates outside the range.
    """

    tz: tzinfo | None
    zone: str
    aware: bool = False
    dates: Any = None
    midnights: np.ndarray | None = None
    date_outside: np.ndarray | None = None
    form: str = "mixed"
    notes: tuple[str, ...] = ()


def zone_of(text: str | None) -> tzinfo | None:
    """The time zone a time column's unit names, or ``None`` (not a zone: ``s``, ``hh:mm:ss``).

    Parameters
    ----------
    text : str or None
        ``UTC``, ``Z``, ``GMT``, ``UTC-06:00``, ``+02``, ``CST``, ``America/Denver`` ...
    """
    if not text or not text.strip():
        return None
    t = text.strip()
    up = t.upper()
    if up in _ABBREVIATIONS:
        return timezone(timedelta(hours=_ABBREVIATIONS[up]), up if up not in ("Z", "GMT") else "UTC")
    m = re.fullmatch(r"(?:UTC|GMT)?\s*([+-])\s*(\d{1,2})(?::?(\d{2}))?", up)
    if m:
        hours, minutes = int(m.group(2)), int(m.group(3) or 0)
        if hours <= 14 and minutes < 60:
            sign = -1 if m.group(1) == "-" else 1
            return timezone(sign * timedelta(hours=hours, minutes=minutes))
        return None
    if "/" in t and re.fullmatch(r"[A-Za-z_]+(/[A-Za-z_+\-0-9]+)+", t):
        from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

        try:
            return ZoneInfo(t)
        except (ZoneInfoNotFoundError, ValueError):
            return None
    return None


def _zone_name(zone: tzinfo) -> str:
    key = getattr(zone, "key", None)
    if key:
        return str(key)
    offset = zone.utcoffset(None) or timedelta(0)
    if offset == timedelta(0):
        return "UTC"
    minutes = int(offset.total_seconds() // 60)
    return f"UTC{'+' if minutes >= 0 else '-'}{abs(minutes) // 60:02d}:{abs(minutes) % 60:02d}"


def _strip(text: Any) -> Any:
    import pandas as pd

    return pd.Series(text).astype("string").str.strip().replace("", pd.NA)


def _ns(parsed: Any) -> tuple[np.ndarray, np.ndarray]:
    """Nanoseconds since the epoch of parsed date-times (a pandas Series or index, naive or
    UTC), NAT where missing or outside the range nanoseconds hold; and which were outside."""
    import pandas as pd

    values = pd.DatetimeIndex(parsed)
    if values.tz is not None:
        values = values.tz_convert("UTC").tz_localize(None)
    us = values.as_unit("us").asi8
    missing = np.asarray(values.isna())
    outside = ~missing & ((us < _NS_RANGE_US[0]) | (us > _NS_RANGE_US[1]))
    ns = np.where(missing | outside, NAT, np.where(missing | outside, 0, us) * 1000)
    return ns.astype(np.int64), outside


def _dates(uniques: Any, hint: str | None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Midnight [ns since the epoch, naive] of each distinct date text, NAT where none reads;
    which read but lie outside the range; and the notes (module notes: the date's order)."""
    import pandas as pd

    values = pd.Series(uniques, dtype="string")
    best, best_n, parsed_best = None, 0, None
    counts = {}
    for fmt in _DATE_FORMATS:
        parsed = pd.to_datetime(values, format=fmt, errors="coerce")
        n = int(parsed.notna().sum())
        counts[fmt] = (n, parsed)
        if n > best_n:
            best, best_n, parsed_best = fmt, n, parsed
    notes: list[str] = []
    if best is None:  # no one format: each as pandas reads it
        parsed_best = pd.to_datetime(values, format="mixed", errors="coerce")
    else:
        month_first = _DAY_FIRST.get(best)
        day_first = next((d for d, m in _DAY_FIRST.items() if m == best), None)
        pair = (best, month_first) if month_first else (day_first, best) if day_first else None
        if pair and counts[pair[0]][0] == counts[pair[1]][0]:  # ambiguous: no day above 12
            day_hint = bool(hint) and normalise(hint).startswith("DD")
            chosen = pair[0] if day_hint else pair[1]
            parsed_best = counts[chosen][1]
            if not day_hint and not (hint and normalise(hint).startswith("MM")):
                notes.append(f"time: dates such as {values.dropna().iloc[0]!r} read month first "
                             f"({chosen.replace('%', '')}), as North American EDR exports write them; name the "
                             "date column DD/MM/YYYY for day-first dates")
    out, outside = _ns(parsed_best)
    n_out = int(outside.sum())
    if n_out:
        notes.append(f"time: {n_out} date{'s' if n_out > 1 else ''} outside 1677-09-21 to 2262-04-11 "
                     "(beyond what drillscope's time base holds) read as missing")
    return out, outside, notes


def _times_of_day(uniques: Any) -> np.ndarray:
    """Nanoseconds after midnight of each distinct time-of-day text (``13:05:09``,
    ``13:05:09.250``, ``1:05:09 PM``, ``25:00:00``), NAT where none reads: ``HH:MM:SS``
    (:data:`_CLOCK`) by an explicit ISO format, vectorised; any other text as pandas reads
    a time delta, else a clock time (the same nanoseconds for ``HH:MM:SS``, per cell)."""
    import pandas as pd

    values = pd.Series(uniques, dtype="string")
    out = np.full(len(values), NAT, np.int64)
    if not len(values):
        return out
    clock = values.str.fullmatch(_CLOCK).fillna(False).to_numpy(dtype=bool)
    if clock.any():
        parsed = pd.to_datetime("1970-01-01 " + values[clock], format="ISO8601", errors="coerce")
        out[clock] = parsed.to_numpy(dtype="datetime64[ns]").astype(np.int64)
    if not clock.all():
        other = values[~clock]
        rest = pd.to_timedelta(other, errors="coerce").to_numpy(dtype="timedelta64[ns]").astype(np.int64)
        missing = rest == NAT
        if missing.any():
            parsed = pd.to_datetime("1970-01-01 " + other[missing], format="mixed", errors="coerce")
            rest[missing] = parsed.to_numpy(dtype="datetime64[ns]").astype(np.int64)
        out[~clock] = rest
    return out


def normalise(name: str) -> str:
    """Upper case, letters and digits only."""
    return re.sub(r"[^A-Z0-9]", "", name.upper())


def _holds_dates(text: Any) -> bool:
    """Whether the sampled cells of a time column hold a date too (``2021/03/04 13:05:09``)."""
    sample = text.dropna().head(SAMPLE)
    return bool(len(sample)) and all(re.search(r"\d{4}[-/.]\d{1,2}[-/.]\d{1,2}|\d{1,2}[-/.]\d{1,2}[-/.]\d{4}", s)
                                     is not None for s in sample)


def _first_stamp(text: Any) -> str | None:
    """The first cell of a stripped time column pandas would infer a format from."""
    return next((s for s in text.dropna() if s not in _NAT_TEXT), None)


def sample_complete(time_text: Any) -> bool:
    """Whether the first cells of a time column hold all :func:`plan_stamps` looks at
    (:data:`SAMPLE` non-empty cells, and a first stamp to infer a format from): then a plan
    made from them is the plan of the whole column.

    Parameters
    ----------
    time_text : array-like of str
        The time column's first cells, in order.
    """
    text = _strip(time_text).dropna()
    return len(text) >= SAMPLE and _first_stamp(text) is not None


def holds_dates(time_text: Any) -> bool:
    """Whether a time column's first cells are whole stamps (``2021/03/04 13:05:09``): a date
    column beside it is then left unread.

    Parameters
    ----------
    time_text : array-like of str
        The time column's first cells, :func:`sample_complete`.
    """
    return _holds_dates(_strip(time_text))


def distinct(date_text: Any) -> Any:
    """The distinct cells of a date column [text, stripped], in the order they first appear.

    Parameters
    ----------
    date_text : array-like of str
        A date column, or a block of it.
    """
    return _strip(date_text).dropna().unique()


def _format_of(text: Any) -> str:
    """The pandas format of a stripped date-time column's first stamp, ``mixed`` if none."""
    first = _first_stamp(text)
    if first is None:
        return "mixed"
    from pandas.tseries.api import guess_datetime_format

    with warnings.catch_warnings():  # "dayfirst=False was specified": the format says which
        warnings.simplefilter("ignore", UserWarning)
        return guess_datetime_format(first) or "mixed"


def plan_stamps(time_text: Any, dates: Any | None = None, *, zone: str | None = None,
                date_name: str | None = None) -> StampPlan:
    """How a file's time stamps are read (module notes), from its whole date column's
    distinct cells and its time column's first cells.

    Parameters
    ----------
    time_text : array-like of str
        The time column's cells: all of them, or its first ones (:func:`sample_complete`).
    dates : array-like of str, optional
        The date column's cells, all, or its distinct ones (:func:`distinct`) over the
        whole file; ``None``: no date column (or one :func:`holds_dates` leaves unread).
    zone : str, optional
        The time column's unit (:func:`zone_of`): the zone of naive stamps.
    date_name : str, optional
        The date column's header name (``DD/MM/YYYY`` settles an ambiguous order).

    Returns
    -------
    StampPlan
    """
    import pandas as pd

    tz = zone_of(zone)
    text = _strip(time_text)
    if dates is not None and not _holds_dates(text):
        values = pd.Index(distinct(dates))
        midnights, outside, notes = _dates(values, date_name)
        return StampPlan(tz, _zone_name(tz) if tz is not None else "UTC", False, values, midnights, outside,
                         notes=tuple(notes))
    sample = text.dropna().head(SAMPLE)
    aware = bool(len(sample)) and all(_OFFSET.search(s) is not None for s in sample)
    name = "offset in the stamps" if aware else _zone_name(tz) if tz is not None else "UTC"
    return StampPlan(tz, name, aware, form=_format_of(text))


def block_stamps(plan: StampPlan, time_text: Any, date_text: Any | None = None) -> Stamps:
    """The time stamps of a block of rows (any rows of the file, the whole column too), as
    ``plan`` reads them: each row on its own, so blocks give what the whole column gives.

    Parameters
    ----------
    plan : StampPlan
        The file's (:func:`plan_stamps`).
    time_text : array-like of str
        The block's time column.
    date_text : array-like of str, optional
        The block's date column, where the plan reads one (:attr:`StampPlan.dates`).

    Returns
    -------
    Stamps
        Without notes (:func:`stamp_notes` makes them, for the file).
    """
    import pandas as pd

    text = _strip(time_text)
    if plan.dates is not None:
        dates = _strip(date_text)
        d_codes, d_uniques = pd.factorize(dates)
        t_codes, t_uniques = pd.factorize(text)
        at = plan.dates.get_indexer(d_uniques)  # -1 (not a date of the plan): none
        day = np.append(plan.midnights, NAT)[at]
        day_ns = np.append(day, NAT)[d_codes]  # code -1 (empty) -> NAT
        outside = np.append(np.append(plan.date_outside, False)[at], False)[d_codes]
        clock_ns = np.append(_times_of_day(t_uniques), NAT)[t_codes]
        ok = (day_ns != NAT) & (clock_ns != NAT)
        ns = np.where(ok, day_ns + np.where(ok, clock_ns, 0), NAT)  # int64: a sum past the range wraps
        counted = ok & (((clock_ns > 0) & (ns < day_ns)) | ((clock_ns < 0) & (ns > day_ns))
                        | (ns < _NS_RANGE[0]) | (ns > _NS_RANGE[1]))
        ns[counted] = NAT
        outside |= counted
        given = dates.notna().to_numpy() & text.notna().to_numpy()
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            parsed = pd.to_datetime(text, utc=True, errors="coerce", format=plan.form)
            retry = parsed.isna() & text.notna()
            if plan.form != "mixed" and retry.any():  # not all in the first stamp's format
                parsed[retry] = pd.to_datetime(text[retry], utc=True, errors="coerce", format="mixed")
        ns, outside = _ns(parsed)
        counted = outside.copy()
        given = text.notna().to_numpy()
    if not plan.aware and plan.tz is not None:
        ok = ns != NAT
        edge = ok & ((ns < _NS_RANGE[0] + _DAY_NS) | (ns > _NS_RANGE[1] - _DAY_NS))
        if edge.any():
            ok &= ~edge
            outside |= edge
            counted |= edge
        local = pd.DatetimeIndex(ns[ok].astype("datetime64[ns]")).tz_localize(plan.tz, ambiguous="NaT",
                                                                              nonexistent="NaT")
        shifted = np.full(ns.shape, NAT, np.int64)
        shifted[ok] = local.tz_convert("UTC").tz_localize(None).asi8
        ns = shifted
    bad = (ns == NAT) & given
    return Stamps(ns, bad, plan.zone, outside & bad, int((counted & bad).sum()))


def stamp_notes(plan: StampPlan, beyond: int) -> list[str]:
    """The warnings of a file's stamps: the plan's, the stamps outside the range (``beyond``
    of them, summed over the blocks: :attr:`Stamps.beyond`), naive stamps read as UTC.

    Parameters
    ----------
    plan : StampPlan
    beyond : int
    """
    notes = list(plan.notes)
    if beyond:
        notes.append(f"time: {beyond} stamp{'s' if beyond > 1 else ''} outside 1677-09-21 to 2262-04-11 "
                     "(beyond what drillscope's time base holds) read as missing")
    if not plan.aware and plan.tz is None:
        notes.append("time: the time stamps carry no time zone and are read as UTC; give the zone as the time "
                     "column's unit (e.g. 'Time (UTC-06:00)') or with --map time=COLUMN:ZONE")
    return notes


def parse_stamps(time_text: Any, date_text: Any | None = None, *, zone: str | None = None,
                 date_name: str | None = None) -> Stamps:
    """Time stamps from a date-time column, or from a date column and a time-of-day column:
    :func:`plan_stamps` and :func:`block_stamps` over the whole columns.

    Parameters
    ----------
    time_text : array-like of str
        The time column's cells (a full stamp, or the time of day when ``date_text`` is given).
    date_text : array-like of str, optional
        The date column's cells, one per row.
    zone : str, optional
        The time column's unit (:func:`zone_of`): the zone of naive stamps.
    date_name : str, optional
        The date column's header name (``DD/MM/YYYY`` settles an ambiguous order).

    Returns
    -------
    Stamps
    """
    plan = plan_stamps(time_text, date_text, zone=zone, date_name=date_name)
    stamps = block_stamps(plan, time_text, date_text if plan.dates is not None else None)
    stamps.notes = stamp_notes(plan, stamps.beyond)
    return stamps
