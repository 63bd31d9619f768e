"""Vendor channel mnemonics and explicit channel maps.

:data:`ALIASES` maps each canonical role (plus ``time`` and ``date``) to the mnemonics that
name it in field exports, compared after :func:`normalise_name` (upper case, letters and
digits only). Anything the table misses, and headerless files, are mapped explicitly with a
:class:`ChannelMap`: from ``--map ROLE=COLUMN[:UNIT]`` on the command line, or from a TOML
file::

    [channels]
    time = { column = 1, unit = "s" }            # 1-based column number ...
    surface_speed = { column = "TD_RPM", unit = "rpm" }   # ... or header name
    surface_torque = { column = 9, unit = "ft.lbf", scale = 1.0 }

Vendor tables (:func:`vendor_tables`, one TOML file per vendor in ``drillscope/io/vendors/``)
hold the names one vendor's exports use (Baker Hughes as in the Volve WITSML archive, Pason
EDR, Project Data Clarity). :func:`match_columns` picks the table that names most of a log's
channels, takes each role from it, and fills the rest from :data:`ALIASES`.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from functools import lru_cache
from importlib import resources
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import FormatError
from ..tomlio import read_toml
from .log import ROLES, Log

__all__ = ["ALIASES", "DEFAULT_UNITS", "ColumnSpec", "ChannelMap", "normalise_name", "match_role",
           "load_channel_map", "parse_map_option", "VendorTable", "vendor_tables", "match_columns",
           "resolve_channels", "build_log", "vendor_unit", "PLAIN_UNITS", "unmapped_columns"]

ALIASES: dict[str, tuple[str, ...]] = {
    "time": ("TIME", "TIMES", "ELAPSED", "ELAPSEDTIME", "ETIM", "ETIME", "TIMESTAMP", "DATETIME", "TIMEDATE",
             "HHMMSS", "TIMEOFDAY", "DATEANDTIME", "DATETIMEUTC", "TIMEUTC", "DATETIMESTAMP"),
    "date": ("DATE", "YYYYMMDD", "MMDDYYYY", "DDMMYYYY", "DATEUTC"),
    "surface_speed": ("RPM", "TDRPM", "SRPM", "TOPDRIVERPM", "ROTARYSPEED", "SURFACERPM", "RPMA", "TDSPEED",
                      "ROTARYRPM", "SURFACESPEED", "TOPDRIVESPEED", "TDSRPM", "ROTSPEED"),
    "surface_torque": ("TQ", "TQA", "STOR", "TORQUE", "SURFACETORQUE", "TDTORQUE", "TOPDRIVETORQUE", "TRQ",
                       "TDTQ", "STQ", "ROTARYTORQUE", "TORQUEA", "TDSTORQUE"),
    "surface_angle": ("TDANGLE", "SURFACEANGLE", "ROTARYANGLE", "TOPDRIVEANGLE"),
    "hook_load": ("HKLD", "HKL", "HKLA", "HOOKLOAD"),
    "wob": ("WOB", "SWOB", "WOBA", "WEIGHTONBIT"),
    "bit_depth": ("BITDEPTH", "DBTM", "BDEP", "BITPOSITION", "BITDEPTHMD"),
    "hole_depth": ("HOLEDEPTH", "DMEA", "DEPTH", "DEPT", "HDEP", "HOLEDEPTHMD"),
    "downhole_speed": ("DHRPM", "BITRPM", "DOWNHOLERPM", "BHARPM", "MWDRPM"),
    "block_height": ("BLKPOS", "BPOS", "BLOCKHEIGHT", "BLOCKPOSITION", "BHT", "HKHT"),
    "flow_in": ("FLOWIN", "MFI", "MFIA", "TFLO", "FLWI"),
    "flow_out": ("FLOWOUT", "MFO", "MFOA", "FLWO", "FLOWOUTPCT"),
    "pump_strokes": ("SPM", "SPMT", "TSPM", "PUMPSTROKES", "STROKERATE"),
    "standpipe_pressure": ("SPP", "SPPA", "STANDPIPEPRESSURE", "PUMPPRESSURE"),
    "rop": ("ROP", "ROPA", "RATEOFPENETRATION"),
    "rig_activity": ("RIGACTIVITY", "RIGACTIVITYCODE", "ACTC", "RIGSTATE", "ACTIVITYCODE"),
    "on_bottom": ("ONBOTTOM", "ONBTM", "BITONBOTTOM", "ONBOTTOMFLAG"),
    "in_slips": ("INSLIP", "INSLIPS", "SLIPS", "SLIPSSET", "INSLIPSFLAG"),
}
# canonical role names (as drillscope itself writes them) always match
for _role in ROLES:
    if _role in ALIASES:
        ALIASES[_role] = ALIASES[_role] + (re.sub(r"[^A-Z0-9]", "", _role.upper()),)

#: Units implied by a mnemonic when the header gives none.
DEFAULT_UNITS = {"RPM": "rpm", "TDRPM": "rpm", "SRPM": "rpm", "TOPDRIVERPM": "rpm", "SURFACERPM": "rpm",
                 "RPMA": "rpm", "ROTARYRPM": "rpm", "TDSRPM": "rpm", "DHRPM": "rpm", "BITRPM": "rpm",
                 "DOWNHOLERPM": "rpm", "BHARPM": "rpm", "MWDRPM": "rpm"}


def normalise_name(name: str) -> str:
    """Upper case, letters and digits only: ``"Top Drive RPM"`` -> ``"TOPDRIVERPM"``."""
    return re.sub(r"[^A-Z0-9]", "", name.upper())


_LOOKUP = {alias: role for role, aliases in ALIASES.items() for alias in aliases}


def match_role(name: str) -> str | None:
    """The role a header name stands for, or ``None``."""
    if name in ROLES:
        return name
    return _LOOKUP.get(normalise_name(name))


@dataclass(frozen=True)
class ColumnSpec:
    """Where a role is in a file and in which unit.

    Attributes
    ----------
    column : str or int
        Header name, or 1-based column number.
    unit : str or None
        Unit of the values (``None``: from the header or the mnemonic).
    scale : float
        Extra factor applied before the unit conversion (e.g. psi-scaled torque) [-].
    """

    column: str | int
    unit: str | None = None
    scale: float = 1.0


ChannelMap = dict[str, ColumnSpec]
_MAP_ROLES = ("time", "date", *ROLES)


def _spec(role: str, value: Any, where: str) -> ColumnSpec:
    if role not in _MAP_ROLES:
        known = ", ".join(r for r in ROLES if not r.startswith("truth_"))
        raise FormatError(f"{where}: unknown role {role!r}; map one of time, date, {known}.")
    if not isinstance(value, Mapping) or "column" not in value or set(value) - {"column", "unit", "scale"}:
        raise FormatError(f"{where}: {role} must be written "
                          f"{{ column = NAME or NUMBER, unit = \"...\", scale = 1.0 }}.")
    column, unit, scale = value["column"], value.get("unit"), value.get("scale", 1.0)
    if isinstance(column, bool) or not isinstance(column, (str, int)) or (isinstance(column, int) and column < 1):
        raise FormatError(f"{where}: {role} column = {column!r} must be a header name or a column number from 1.")
    if unit is not None and not isinstance(unit, str):
        raise FormatError(f"{where}: {role} unit = {unit!r} must be a string such as \"rpm\".")
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not scale > 0:
        raise FormatError(f"{where}: {role} scale = {scale!r} must be a positive number.")
    return ColumnSpec(column, unit, float(scale))


def load_channel_map(path: str | os.PathLike[str]) -> ChannelMap:
    """Read a channel-map TOML file (a ``[channels]`` table)."""
    doc = read_toml(path, FormatError)
    if set(doc) != {"channels"} or not isinstance(doc["channels"], Mapping):
        raise FormatError(f"{path}: a channel map holds one [channels] table; see `drillscope inspect --help`.")
    return {role: _spec(role, value, f"{path}: [channels]") for role, value in doc["channels"].items()}


def parse_map_option(options: list[str]) -> ChannelMap:
    """Parse ``ROLE=COLUMN[:UNIT]`` command-line options (COLUMN a name or 1-based number)."""
    out: ChannelMap = {}
    for option in options:
        role, sep, rest = option.partition("=")
        if not sep or not rest:
            raise FormatError(f"--map {option!r} must read ROLE=COLUMN or ROLE=COLUMN:UNIT, e.g. surface_speed=5:rpm.")
        column, _, unit = rest.partition(":")
        value: dict[str, Any] = {"column": int(column) if column.isascii() and column.isdigit() else column}
        if unit:
            value["unit"] = unit
        out[role.strip()] = _spec(role.strip(), value, f"--map {option}")
    return out


@dataclass(frozen=True)
class VendorTable:
    """One vendor's channel names (a TOML file of ``drillscope/io/vendors/``).

    Attributes
    ----------
    key : str
        File stem (``baker_hughes``).
    name : str
        Name shown to the user (``Baker Hughes (Volve WITSML)``).
    roles : dict of str to tuple of str
        Per role, the normalised names (:func:`normalise_name`) in order of preference.
    units : dict of str to str
        The vendor's unit spellings (:func:`unit_key` of each) -> an ordinary unit string
        that :func:`drillscope.io.units.si_factor` converts (``klbs`` -> ``klbf``).
    activity_codes : str or None
        The code list its rig-activity channel uses (a key of
        :data:`drillscope.detect.rigstate.ACTIVITY_TABLES`).
    """

    key: str
    name: str
    roles: dict[str, tuple[str, ...]]
    units: dict[str, str] = field(default_factory=dict)
    activity_codes: str | None = None

    def lookup(self) -> dict[str, str]:
        """Normalised name -> role."""
        return {alias: role for role, aliases in self.roles.items() for alias in aliases}


def _vendor_table(key: str, doc: Mapping[str, Any], where: str) -> VendorTable:
    roles = doc.get("roles")
    if (not isinstance(doc.get("name"), str) or not isinstance(roles, Mapping)
            or set(doc) - {"name", "roles", "units", "activity_codes"}):
        raise FormatError(f"{where}: a vendor table holds name = \"...\", a [roles] table of name lists, and "
                          "optionally a [units] table and activity_codes = \"...\".")
    units = doc.get("units", {})
    if not isinstance(units, Mapping) or not all(isinstance(k, str) and isinstance(v, str) for k, v in units.items()):
        raise FormatError(f"{where}: [units] must map each vendor spelling to a unit string, e.g. klbs = \"klbf\".")
    codes = doc.get("activity_codes")
    if codes is not None and not isinstance(codes, str):
        raise FormatError(f"{where}: activity_codes must name a code list, e.g. activity_codes = \"wits0\".")
    out: dict[str, tuple[str, ...]] = {}
    for role, names in roles.items():
        if role not in _MAP_ROLES:
            raise FormatError(f"{where}: unknown role {role!r}; use one of time, date, {', '.join(ROLES)}.")
        if not isinstance(names, list) or not names or not all(isinstance(n, str) and normalise_name(n) for n in names):
            raise FormatError(f"{where}: {role} must be a list of channel names, e.g. [\"SURF_RPM\"].")
        out[role] = tuple(normalise_name(n) for n in names)
    return VendorTable(key, doc["name"], out, {unit_key(k): v for k, v in units.items()}, codes)


@lru_cache(maxsize=1)
def vendor_tables() -> tuple[VendorTable, ...]:
    """The vendor tables shipped in ``drillscope/io/vendors/``, by file name."""
    import tomllib

    folder = resources.files("drillscope.io") / "vendors"
    tables = []
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            where = f"drillscope/io/vendors/{entry.name}"
            try:
                doc = tomllib.loads(entry.read_text(encoding="utf-8"))
            except tomllib.TOMLDecodeError as exc:
                raise FormatError(f"{where}: not valid TOML ({exc}); reinstall drillscope.") from None
            tables.append(_vendor_table(entry.name[:-5], doc, where))
    return tuple(tables)


#: Unit spellings of a plain number (a code, a flag, a share of something unnamed), as
#: :func:`unit_key` gives them: a physical channel in one of them has no usable unit.
PLAIN_UNITS = ("unitless", "", "none", "dimensionless", "code", "na", "1")


def unit_key(unit: str) -> str:
    """A unit spelling compared as vendor tables list it: lower case, without white space,
    ``_``, ``-`` or ``.`` (``"kft_lb"``, ``"KFT-LB"`` -> ``"kftlb"``; ``"(unitless)"`` -> ``"unitless"``)."""
    return re.sub(r"[\s_.\-()\[\]]", "", unit.lower())


def vendor_unit(unit: str | None, table: str | None = None) -> str | None:
    """The ordinary unit string for a vendor's spelling of a unit (``klbs`` -> ``klbf``,
    ``ft_per_hr`` -> ``ft/h``), from the ``[units]`` of the vendor table named ``table``
    first, then of every vendor table; any other spelling as it is.

    Parameters
    ----------
    unit : str or None
        The unit as the file spells it (``None``: none given, returned as it is).
    table : str, optional
        The name of the vendor table that matched the log (:func:`match_columns`).
    """
    if unit is None:
        return None
    key = unit_key(unit)
    tables = sorted(vendor_tables(), key=lambda t: t.name != table)
    for t in tables:
        if key in t.units:
            return t.units[key]
    return unit


def is_plain_unit(unit: str | None) -> bool:
    """Whether ``unit`` (as the file spells it) names a plain number (:data:`PLAIN_UNITS`,
    ``-``), not a physical unit; ``None`` (no unit given) is not."""
    if unit is None:
        return False
    key = unit_key(unit)
    return key in PLAIN_UNITS or unit.strip() == "-"


def table_named(name: str | None) -> VendorTable | None:
    """The vendor table whose ``name`` (as :func:`match_columns` returns it) is ``name``."""
    return next((t for t in vendor_tables() if t.name == name), None) if name else None


def unmapped_columns(names: Sequence[str], used: Sequence[int], skip: Sequence[str] = ()) -> list[str]:
    """The channel names of ``names`` that no role took (``used`` holds the indices taken),
    in column order, leaving out the names in ``skip`` (compared normalised)."""
    taken = set(used)
    skipped = {normalise_name(n) for n in skip}
    return [n for j, n in enumerate(names) if j not in taken and normalise_name(n) not in skipped]


def match_columns(names: Sequence[str], taken: Mapping[str, int] | None = None,
                  units: Sequence[str | None] | None = None) -> tuple[dict[str, int], str | None]:
    """Roles found among a log's channel names.

    The vendor table naming most of ``names`` (at least two; ties go to the first by file
    name) gives each of its roles the first of its names the log holds; every other role
    comes from :data:`ALIASES` (first column wins), never from a column already used.
    With ``units``, a physical role (one whose SI unit is not ``-``) passes over a channel in
    a plain-number unit (:func:`is_plain_unit`: a torque logged ``(unitless)`` as a share of
    motor current) while a later name of the role has a unit; with none, it takes the
    plain one (and the reader asks for its unit).

    Parameters
    ----------
    names : sequence of str
        Channel names (header cells, mnemonics) in column order.
    taken : dict of str to int, optional
        Roles already placed (an explicit channel map) and their columns: kept as they are.
    units : sequence of str or None, optional
        Each channel's unit as the file gives it.

    Returns
    -------
    columns : dict of str to int
        Role -> index into ``names`` (``taken`` included).
    table : str or None
        Name of the vendor table that matched, or ``None``.
    """
    columns = dict(taken or {})
    used = set(columns.values())
    normal = [normalise_name(n) for n in names]
    best, best_score = None, 1
    for table in vendor_tables():
        lookup = table.lookup()
        score = sum(1 for n in normal if n in lookup)
        if score > best_score:
            best, best_score = table, score
    def plain(role: str, j: int) -> bool:
        return units is not None and role in ROLES and ROLES[role][0] != "-" and is_plain_unit(units[j])

    if best is not None:
        for role, aliases in best.roles.items():
            if role in columns:
                continue
            found = [j for alias in aliases for j, n in enumerate(normal) if n == alias and j not in used]
            if found:
                j = next((j for j in found if not plain(role, j)), found[0])
                columns[role] = j
                used.add(j)
    fallback: dict[str, int] = {}
    for j, name in enumerate(names):
        role = match_role(name)
        if role and role not in columns and j not in used:
            if plain(role, j):
                fallback.setdefault(role, j)
                continue
            columns[role] = j
            used.add(j)
    for role, j in fallback.items():
        if role not in columns and j not in used:
            columns[role] = j
            used.add(j)
    return columns, best.name if best is not None else None


def resolve_channels(where: str, names: Sequence[str], units: Sequence[str | None],
                     channel_map: ChannelMap | None, required: Sequence[str] = (),
                     exclude: Sequence[int] = ()) -> tuple[dict[str, tuple[int, str, float]], str | None]:
    """Each role's channel in a log whose channels have names and units (WITSML curves, LAS
    curves, DLIS channels): an explicit map first, then :func:`match_columns`.

    Parameters
    ----------
    where : str
        The file, for messages.
    names, units : sequence
        Channel names and their units as the file gives them (``None``: none given).
    channel_map : dict of role to ColumnSpec, optional
        Explicit channels (by name, or 1-based position in ``names``), units and scales.
    required : sequence of str
        Roles that must be found.
    exclude : sequence of int
        Channels never matched by name (the index).

    Returns
    -------
    specs : dict of str to (int, str, float)
        Role -> (index into ``names``, unit, scale); ``time`` and ``date`` are left out.
    table : str or None
        The vendor table that matched (:func:`match_columns`).

    Raises
    ------
    FormatError
        A mapped channel that is not there, a required role not found, or a channel without
        a unit.
    """
    taken: dict[str, int] = {f"index {j}": j for j in exclude}  # placeholders: never a role
    explicit: dict[str, tuple[str | None, float]] = {}
    for role, spec in (channel_map or {}).items():
        if isinstance(spec.column, int):
            if spec.column > len(names):
                raise FormatError(f"{where}: the map puts {role} in channel {spec.column}, but the log has "
                                  f"{len(names)} channels.")
            j = spec.column - 1
        else:
            j = next((i for i, n in enumerate(names) if normalise_name(n) == normalise_name(spec.column)), -1)
            if j < 0:
                raise FormatError(f"{where}: the map names channel {spec.column!r} for {role}, but the log has "
                                  f"{', '.join(names)}; use one of those names or a channel number.")
        taken[role] = j
        explicit[role] = (spec.unit, spec.scale)
    columns, table = match_columns(names, taken, units)
    specs: dict[str, tuple[int, str, float]] = {}
    for role, j in columns.items():
        if role not in ROLES:
            continue
        unit, scale = explicit.get(role, (None, 1.0))
        unit = unit or units[j] or DEFAULT_UNITS.get(normalise_name(names[j])) or (
            "-" if ROLES[role][0] == "-" else None)  # a code needs no unit
        if unit is None:
            raise FormatError(f"{where}: channel {names[j]!r} ({role}) has no unit; map it with "
                              f"--map {role}={names[j]}:UNIT.")
        specs[role] = (j, unit, scale)
    for role in required:
        if role not in specs:
            raise FormatError(f"{where}: no channel for {role}; found {', '.join(names)}; map it with "
                              f"--map {role}=NAME:UNIT or a channel-map file.")
    return specs, table


def build_log(where: str, index: np.ndarray, specs: Mapping[str, tuple[int, str, float]], names: Sequence[str],
              column: Callable[[int], np.ndarray], policy: str, *, depth: bool = False,
              null: float | None = None, start_time: datetime | None = None, row: str = "data row",
              reader: str = "", version: str = "", metadata: Mapping[str, str] | None = None,
              history: str = "", warnings: Sequence[str] = ()) -> Log:
    """The canonical log of a reader that has its index and its channels as arrays.

    The index is cleaned as :class:`drillscope.io.qc.TimeOrder` does (strict: a backward step
    is an error naming the row; lenient: dropped and counted; repeated stamps dropped),
    shifted to start at 0, each role's channel converted once to SI with ``null`` and
    :data:`drillscope.io.qc.NULL_SENTINELS` set missing (counted), then :func:`drillscope.io.qc.finish`.

    Parameters
    ----------
    where : str
        The file (or folder), for messages and ``Log.source``.
    index : ndarray
        Time [s] (or depth [m] when ``depth``), one per row, NaN where unreadable.
    specs : dict of str to (int, str, float)
        From :func:`resolve_channels`.
    names : sequence of str
        Channel names.
    column : callable
        The raw values (float, NaN for empty cells) of channel ``j``, one per row.
    policy : str
        ``strict`` or ``lenient``.
    depth : bool
        The index is depth: ``Log.time`` holds it [m] and ``metadata["index"]`` is ``"depth"``.
    null : float, optional
        The file's own null value.
    start_time : datetime, optional
        Absolute time of index 0 (a time index); ``Log.start_time`` is that of the first kept row.
    row : str
        What a row is called in messages (``data row``, ``line``, ``frame row``).
    """
    from . import qc
    from .log import Channel, role_unit
    from .units import si_factor

    order = qc.TimeOrder("lenient", where)
    keep = order.add(index, range(1, index.size + 1))
    order.refuse_backward(policy, row, "depth" if depth else "time")
    log_warnings = list(warnings) + [w.replace(" at line ", f" at {row} ") for w in order.warnings()]
    t = index[keep]
    if t.size == 0:
        raise FormatError(f"{where}: no row has a usable {'depth' if depth else 'time'} index; check the index "
                          "channel.")
    offset = 0.0 if depth else float(t[0])
    if start_time is not None:
        start_time = start_time + timedelta(microseconds=round(offset * 1e6))
    t = t - offset
    sentinels = qc.null_sentinels(null)
    channels: dict[str, Channel] = {}
    ranges: dict[str, tuple[int, float, float]] = {}
    for role, (j, unit, scale) in specs.items():
        ordinary = vendor_unit(unit) or unit  # a vendor's spelling (klbs, ft_per_hr) as an ordinary unit
        si = role_unit(role, ordinary)
        factor = si_factor(ordinary, si, f"{where}: channel {names[j]!r}") * scale
        values, n_empty, hits, ranges[role], n_inf = qc.convert_channel([np.asarray(column(j), np.float64)],
                                                                        sentinels, keep, factor)
        if n_empty:
            log_warnings.append(f"{role}: {qc.counted(n_empty, 'empty cell')} left missing")
        if hits.sum():
            found = ", ".join(f"{v:g}" for v, n in sorted(zip(sentinels, hits)) if n)
            log_warnings.append(f"{role}: {qc.counted(int(hits.sum()), 'null value')} ({found}) set missing")
        log_warnings.extend(qc.non_finite_warning(role, n_inf))
        channels[role] = Channel(values, si, names[j], unit, "none" if factor == 1.0 else f"× {factor:.10g}")
    meta = dict(metadata or {})
    if depth:
        meta["index"] = "depth"
    log = qc.finish(Log(t, channels, start_time=start_time, source=where, reader=reader, warnings=log_warnings,
                        history=[f"read by {reader} {version}: {t.size} of {index.size} rows, policy {policy}"
                                 + (f", time offset {offset:g} s removed" if offset else "")
                                 + (f"; {history}" if history else "")],
                        metadata=meta), ranges)
    if depth:
        log.rotating = []  # rotating segments are spans of time
    return log
