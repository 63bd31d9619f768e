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

Vendor tables (:func:`vendor_tables`, one TOML file per vendor in ``drillscope/vendors/``)
hold the names one vendor's exports use (Baker Hughes as in the Volve WITSML archive, Pason
EDR, Project Data Clarity). :func:`match_columns` picks the table that names most of a log's
channels, takes each role from it, and fills the rest from :data:`ALIASES`.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any, Mapping, Sequence

from .errors import FormatError
from .log import ROLES
from .tomlio import read_toml

__all__ = ["ALIASES", "DEFAULT_UNITS", "ColumnSpec", "ChannelMap", "normalise_name", "match_role",
           "load_channel_map", "parse_map_option", "VendorTable", "vendor_tables", "match_columns"]

ALIASES: dict[str, tuple[str, ...]] = {
    "time": ("TIME", "TIMES", "ELAPSED", "ELAPSEDTIME", "ETIM", "ETIME", "TIMESTAMP", "DATETIME", "TIMEDATE"),
    "date": ("DATE", "YYYYMMDD"),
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
        raise FormatError(f"{where}: unknown role {role!r}; map one of time, date, {', '.join(r for r in ROLES if not r.startswith('truth_'))}.")
    if not isinstance(value, Mapping) or "column" not in value or set(value) - {"column", "unit", "scale"}:
        raise FormatError(f"{where}: {role} must be written {{ column = NAME or NUMBER, unit = \"...\", scale = 1.0 }}.")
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
        value: dict[str, Any] = {"column": int(column) if column.isdigit() else column}
        if unit:
            value["unit"] = unit
        out[role.strip()] = _spec(role.strip(), value, f"--map {option}")
    return out


@dataclass(frozen=True)
class VendorTable:
    """One vendor's channel names (a TOML file of ``drillscope/vendors/``).

    Attributes
    ----------
    key : str
        File stem (``baker_hughes``).
    name : str
        Name shown to the user (``Baker Hughes (Volve WITSML)``).
    roles : dict of str to tuple of str
        Per role, the normalised names (:func:`normalise_name`) in order of preference.
    """

    key: str
    name: str
    roles: dict[str, tuple[str, ...]]

    def lookup(self) -> dict[str, str]:
        """Normalised name -> role."""
        return {alias: role for role, aliases in self.roles.items() for alias in aliases}


def _vendor_table(key: str, doc: Mapping[str, Any], where: str) -> VendorTable:
    roles = doc.get("roles")
    if not isinstance(doc.get("name"), str) or not isinstance(roles, Mapping) or set(doc) - {"name", "roles"}:
        raise FormatError(f"{where}: a vendor table holds name = \"...\" and a [roles] table of name lists.")
    out: dict[str, tuple[str, ...]] = {}
    for role, names in roles.items():
        if role not in _MAP_ROLES:
            raise FormatError(f"{where}: unknown role {role!r}; use one of time, date, {', '.join(ROLES)}.")
        if not isinstance(names, list) or not names or not all(isinstance(n, str) and normalise_name(n) for n in names):
            raise FormatError(f"{where}: {role} must be a list of channel names, e.g. [\"SURF_RPM\"].")
        out[role] = tuple(normalise_name(n) for n in names)
    return VendorTable(key, doc["name"], out)


@lru_cache(maxsize=1)
def vendor_tables() -> tuple[VendorTable, ...]:
    """The vendor tables shipped in ``drillscope/vendors/``, by file name."""
    import tomllib

    folder = resources.files("drillscope") / "vendors"
    tables = []
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            where = f"drillscope/vendors/{entry.name}"
            try:
                doc = tomllib.loads(entry.read_text(encoding="utf-8"))
            except tomllib.TOMLDecodeError as exc:
                raise FormatError(f"{where}: not valid TOML ({exc}); reinstall drillscope.") from None
            tables.append(_vendor_table(entry.name[:-5], doc, where))
    return tuple(tables)


def match_columns(names: Sequence[str], taken: Mapping[str, int] | None = None) -> tuple[dict[str, int], str | None]:
    """Roles found among a log's channel names.

    The vendor table naming most of ``names`` (at least two; ties go to the first by file
    name) gives each of its roles the first of its names the log holds; every other role
    comes from :data:`ALIASES` (first column wins), never from a column already used.

    Parameters
    ----------
    names : sequence of str
        Channel names (header cells, mnemonics) in column order.
    taken : dict of str to int, optional
        Roles already placed (an explicit channel map) and their columns: kept as they are.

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
    if best is not None:
        for role, aliases in best.roles.items():
            if role in columns:
                continue
            for alias in aliases:
                j = next((j for j, n in enumerate(normal) if n == alias and j not in used), None)
                if j is not None:
                    columns[role] = j
                    used.add(j)
                    break
    for j, name in enumerate(names):
        role = match_role(name)
        if role and role not in columns and j not in used:
            columns[role] = j
            used.add(j)
    return columns, best.name if best is not None else None
