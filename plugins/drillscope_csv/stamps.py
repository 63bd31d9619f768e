"""Time stamps of field CSV exports: one date-time column, or a date column and a time-of-day
column (EDR exports: ``YYYY/MM/DD`` and ``HH:MM:SS``, or ``Date`` and ``Time``), with or
without a time zone.

A date column and a time column are parsed each over its distinct values only (a month at
1 s holds 30 dates and 86,400 times of day among 2.6 million rows), then added. The date's
order (year first, month first, day first) is the one format that reads every distinct
date; where month-first and day-first both do (no day above 12), the header's name decides
(``DD/MM/YYYY``), else month first, as North American EDR exports write, and the log's
warnings say so. Stamps with an offset (``Z``, ``+02:00``) are converted to UTC; naive ones
are read in the zone the time column's unit names (``Time (UTC-06:00)``, ``(CST)``,
``(America/Denver)``, or ``--map time=COLUMN:ZONE``), else as UTC, and the warnings say so.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from datetime import timedelta, timezone, tzinfo
from typing import Any

import numpy as np

__all__ = ["Stamps", "parse_stamps", "zone_of"]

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
    notes : list of str
        Warnings for the log: naive stamps read as UTC, a month-first guess.
    """

    ns: np.ndarray
    bad: np.ndarray
    zone: str
    notes: list[str] = field(default_factory=list)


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


#: The range of time stamps a nanosecond datetime64 holds (1677-09-21 to 2262-04-11), as
#: microseconds since the epoch; stamps beyond it (which pandas 3 parses at microseconds)
#: would wrap silently in a conversion to nanoseconds, so they are read as missing and counted.
_NS_RANGE_US = (-9_223_372_036_854_775, 9_223_372_036_854_775)


def _ns(parsed: Any) -> tuple[np.ndarray, int]:
    """Nanoseconds since the epoch of parsed date-times (a pandas Series or index, naive or
    UTC), NAT where missing or outside the range nanoseconds hold; and how many were outside."""
    import pandas as pd

    values = pd.DatetimeIndex(parsed)
    if values.tz is not None:
        values = values.tz_convert("UTC").tz_localize(None)
    us = values.as_unit("us").asi8
    missing = values.isna()
    outside = ~missing & ((us < _NS_RANGE_US[0]) | (us > _NS_RANGE_US[1]))
    ns = np.where(missing | outside, NAT, np.where(missing | outside, 0, us) * 1000)
    return ns.astype(np.int64), int(outside.sum())


def _dates(uniques: Any, hint: str | None) -> tuple[np.ndarray, list[str]]:
    """Midnight [ns since the epoch, naive] of each distinct date text, NAT where none reads."""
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
    if outside:
        notes.append(f"time: {outside} date{'s' if outside > 1 else ''} outside 1677-09-21 to 2262-04-11 "
                     "(beyond what drillscope's time base holds) read as missing")
    return out, notes


def _times_of_day(uniques: Any) -> np.ndarray:
    """Nanoseconds after midnight of each distinct time-of-day text (``13:05:09``,
    ``13:05:09.250``, ``1:05:09 PM``), NAT where none reads."""
    import pandas as pd

    values = pd.Series(uniques, dtype="string")
    out = pd.to_timedelta(values, errors="coerce").to_numpy(dtype="timedelta64[ns]").astype(np.int64)
    missing = out == NAT
    if missing.any():
        clock = pd.to_datetime("1970-01-01 " + values[missing], format="mixed", errors="coerce")
        out[missing] = clock.to_numpy(dtype="datetime64[ns]").astype(np.int64)
    return out


def normalise(name: str) -> str:
    """Upper case, letters and digits only."""
    return re.sub(r"[^A-Z0-9]", "", name.upper())


def _holds_dates(text: Any) -> bool:
    """Whether the sampled cells of a time column hold a date too (``2021/03/04 13:05:09``)."""
    sample = text.dropna().head(20)
    return bool(len(sample)) and all(re.search(r"\d{4}[-/.]\d{1,2}[-/.]\d{1,2}|\d{1,2}[-/.]\d{1,2}[-/.]\d{4}", s)
                                     is not None for s in sample)


def parse_stamps(time_text: Any, date_text: Any | None = None, *, zone: str | None = None,
                 date_name: str | None = None) -> Stamps:
    """Time stamps from a date-time column, or from a date column and a time-of-day column.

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
    import pandas as pd

    tz = zone_of(zone)
    text = _strip(time_text)
    notes: list[str] = []
    aware = False
    if date_text is not None and _holds_dates(text):  # a "Time" column of whole stamps beside a "Date"
        date_text = None
    if date_text is not None:
        dates = _strip(date_text)
        d_codes, d_uniques = pd.factorize(dates)
        t_codes, t_uniques = pd.factorize(text)
        day, notes = _dates(d_uniques, date_name)
        clock = _times_of_day(t_uniques)
        day_ns = np.append(day, NAT)[d_codes]  # code -1 (empty) -> NAT
        clock_ns = np.append(clock, NAT)[t_codes]
        ok = (day_ns != NAT) & (clock_ns != NAT)
        ns = np.where(ok, day_ns + np.where(ok, clock_ns, 0), NAT)
        given = dates.notna().to_numpy() & text.notna().to_numpy()
    else:
        sample = text.dropna().head(20)
        aware = bool(len(sample)) and all(_OFFSET.search(s) is not None for s in sample)
        with warnings.catch_warnings():  # a first stamp pandas cannot infer a format from: each one parsed
            warnings.simplefilter("ignore", UserWarning)
            parsed = pd.to_datetime(text, utc=True, errors="coerce")
        retry = parsed.isna() & text.notna()
        if retry.any():  # not all in the first stamp's format
            parsed[retry] = pd.to_datetime(text[retry], utc=True, errors="coerce", format="mixed")
        ns, outside = _ns(parsed)
        if outside:
            notes.append(f"time: {outside} stamp{'s' if outside > 1 else ''} outside 1677-09-21 to 2262-04-11 "
                         "(beyond what drillscope's time base holds) read as missing")
        given = text.notna().to_numpy()
    if aware:
        name = "offset in the stamps"
    elif tz is not None:
        name = _zone_name(tz)
        ok = ns != NAT
        local = pd.DatetimeIndex(ns[ok].astype("datetime64[ns]")).tz_localize(tz, ambiguous="NaT",
                                                                              nonexistent="NaT")
        shifted = ns.copy()
        shifted[ok] = local.tz_convert("UTC").tz_localize(None).asi8
        ns = shifted
    else:
        name = "UTC"
        notes.append("time: the time stamps carry no time zone and are read as UTC; give the zone as the time "
                     "column's unit (e.g. 'Time (UTC-06:00)') or with --map time=COLUMN:ZONE")
    bad = (ns == NAT) & given
    return Stamps(ns, bad, name, notes)
